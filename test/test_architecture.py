"""The layer rules of the package, checked on its source (every import, at any depth).

    app  ->  ros  ->  io  ->  monitor  ->  model  ->  gears  ->  core  ->  errors, units

A module may import its own layer and the layers to its right, never to its left; only ``ros``
imports rclpy or ROS message packages; the monitor opens no files; there is no import cycle.
"""
import ast
import sys
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / 'gear_modal_ros'
RANK = {'errors': 0, 'units': 0, 'core': 1, 'gears': 2, 'model': 3, 'monitor': 4, 'io': 5,
        'ros': 6, 'app': 7}
ROS = {'rclpy', 'rcl_interfaces', 'std_msgs', 'sensor_msgs', 'diagnostic_msgs',
       'builtin_interfaces', 'rosidl_runtime_py', 'rosbag2_py'}
CORE_THIRD_PARTY = {'numpy', 'scipy', 'numba', 'llvmlite'}
FILE_MODULES = {'pathlib', 'os', 'yaml', 'shutil', 'tempfile', 'io', 'csv', 'glob'}


def modules():
    """{dotted module name: path} of every module in the package."""
    out = {}
    for p in sorted(PKG.rglob('*.py')):
        rel = p.relative_to(PKG.parent).with_suffix('')
        parts = list(rel.parts)
        if parts[-1] == '__init__':
            parts.pop()
        out['.'.join(parts)] = p
    return out


def imports(name: str, path: Path) -> list[tuple[str, int]]:
    """(absolute imported module, line) for every import statement in the module."""
    is_pkg = path.name == '__init__.py'
    base = name.split('.') if is_pkg else name.split('.')[:-1]
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                stem = base[:len(base) - node.level + 1]
                mod = '.'.join(stem + ([node.module] if node.module else []))
            else:
                mod = node.module
            found.append((mod, node.lineno))
            # "from . import x" imports the submodule x
            found += [(f'{mod}.{a.name}', node.lineno) for a in node.names
                      if f'{mod}.{a.name}' in MODULES]
    return found


MODULES = modules()


def layer(mod: str) -> str | None:
    parts = mod.split('.')
    return parts[1] if len(parts) > 1 and parts[0] == 'gear_modal_ros' else None


def internal_edges():
    for name, path in MODULES.items():
        for mod, line in imports(name, path):
            if mod in MODULES and mod != name:
                yield name, mod, line


def test_every_module_belongs_to_a_layer():
    stray = [m for m in MODULES if m.count('.') >= 1 and layer(m) not in RANK
             and m not in ('gear_modal_ros.__main__',)]
    assert not stray, f'modules outside the layers: {stray}'


def upward(edges) -> list[str]:
    """The edges (src, dst, line) that import a higher layer."""
    wrong = []
    for src, dst, line in edges:
        ls, ld = layer(src), layer(dst)
        if src in ('gear_modal_ros', 'gear_modal_ros.__main__') or ld is None:
            continue
        if RANK[ld] > RANK[ls]:
            wrong.append(f'{src}:{line}: {ls} imports {ld} ({dst})')
    return wrong


def test_imports_point_down_the_layers():
    wrong = upward(internal_edges())
    assert not wrong, '\n'.join(wrong)


def test_the_checker_sees_a_wrong_arrow():
    """Guards the checker: an upward import is reported, a downward one is not."""
    assert upward([('gear_modal_ros.core.basis', 'gear_modal_ros.ros.node', 1)])
    assert upward([('gear_modal_ros.monitor.session', 'gear_modal_ros.io.bag', 1)])
    assert not upward([('gear_modal_ros.ros.node', 'gear_modal_ros.core.basis', 1)])


def test_package_import_needs_no_ros():
    """``import gear_modal_ros`` (the public API) reaches neither ros/ nor app/."""
    reached, todo = set(), ['gear_modal_ros']
    while todo:
        m = todo.pop()
        if m in reached:
            continue
        reached.add(m)
        todo += [d for s, d, _ in internal_edges() if s == m]
    bad = sorted(m for m in reached if layer(m) in ('ros', 'app'))
    assert not bad, bad


def test_only_ros_imports_rclpy_and_messages():
    wrong = []
    for name, path in MODULES.items():
        for mod, line in imports(name, path):
            if mod and mod.split('.')[0] in ROS and layer(name) != 'ros':
                wrong.append(f'{path.relative_to(PKG.parent)}:{line}: {mod}')
    assert not wrong, '\n'.join(wrong)


def test_core_needs_only_numerics():
    allowed = CORE_THIRD_PARTY | set(sys.stdlib_module_names) | {'gear_modal_ros'}
    wrong = [f'{MODULES[n].relative_to(PKG.parent)}:{line}: {mod}'
             for n in MODULES if layer(n) == 'core'
             for mod, line in imports(n, MODULES[n]) if mod.split('.')[0] not in allowed]
    assert not wrong, '\n'.join(wrong)


def test_monitor_opens_no_files():
    wrong = []
    for name, path in MODULES.items():
        if layer(name) != 'monitor':
            continue
        for mod, line in imports(name, path):
            if mod.split('.')[0] in FILE_MODULES:
                wrong.append(f'{path.relative_to(PKG.parent)}:{line}: imports {mod}')
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and getattr(node.func, 'id', '') == 'open':
                wrong.append(f'{path.relative_to(PKG.parent)}:{node.lineno}: open()')
    assert not wrong, '\n'.join(wrong)


def test_no_import_cycle():
    graph: dict[str, set] = {m: set() for m in MODULES}
    for src, dst, _ in internal_edges():
        # a module importing its own package's __init__ is not a cycle worth reporting
        if not src.startswith(dst + '.'):
            graph[src].add(dst)
    state, stack = {}, []

    def visit(m):
        state[m] = 'open'
        stack.append(m)
        for d in graph[m]:
            if state.get(d) == 'open':
                raise AssertionError('import cycle: ' + ' -> '.join(stack[stack.index(d):]
                                                                     + [d]))
            if d not in state:
                visit(d)
        stack.pop()
        state[m] = 'done'
    for m in graph:
        if m not in state:
            visit(m)


def test_tests_mirror_the_layout():
    here = Path(__file__).resolve().parent
    dirs = {p.name for p in here.iterdir() if p.is_dir() and not p.name.startswith(('.', '_'))}
    assert {'core', 'gears', 'model', 'monitor', 'io', 'ros', 'app'} <= dirs


def test_functions_fit_on_a_screen():
    """No function outside the compiled kernels has more than 60 lines of code (its
    docstring not counted)."""
    long = []
    for name, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            if any('njit' in ast.unparse(d) for d in node.decorator_list):
                continue
            body = node.body
            if isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                body = body[1:] or body
            lines = node.end_lineno - body[0].lineno + 1
            if lines > 60:
                long.append(f'{path.relative_to(PKG.parent)}:{node.lineno}: {node.name} '
                            f'({lines} lines)')
    assert not long, '\n'.join(long)


def test_the_package_docstring_lists_every_module():
    """The architecture list in ``gear_modal_ros/__init__.py`` names every module (and only
    modules that exist): a new module must say there what it holds."""
    import re
    doc = ast.get_docstring(ast.parse((PKG / '__init__.py').read_text()))
    doc = doc[doc.index('Every module, by layer'):]
    listed = set(re.findall(r'^    ([a-z_0-9]+(?:/[a-z_0-9]+)*/?) ', doc, flags=re.M))
    want = set()
    for name, path in MODULES.items():
        parts = name.split('.')[1:]
        if not parts or parts == ['__main__'] or (path.name == '__init__.py'
                                                   and len(parts) == 1):
            continue
        want.add('/'.join(parts) + ('/' if path.name == '__init__.py' else ''))
    assert want - listed == set(), f'not in the package docstring: {sorted(want - listed)}'
    assert listed - want == set(), f'listed but no such module: {sorted(listed - want)}'
