"""Confinement: with ``allowed_dirs`` the model file and every file it names must resolve
(symlinks and ``..`` resolved) inside an allowed directory, refused before it is opened.

Real files in temporary directories: a tree ``allowed/{models,tables}`` beside ``outside/``,
relative ``../`` names, absolute names, symlinks that escape and symlinks that come in, a FIFO
outside (a read of it would block: the refusal must come first) and ``/etc/passwd``.
"""
import os
import threading
from pathlib import Path

import pytest
import yaml

from conftest import CONFIG, PAPER_CASE
from gear_modal_ros.errors import ModelError
from gear_modal_ros.model.fields import MAX_MESSAGE_CHARS
from gear_modal_ros.model.loader import load_model, model_from_dict

TABLE = 'position_fraction,stiffness_N_per_m\n' + ''.join(
    f'{x / 8:g},{6e8 if x < 5 else 4e8:g}\n' for x in range(9))
SECRET = 'root:x:0:0:SECRET-TOKEN-4711:/root:/bin/bash\n'


@pytest.fixture()
def tree(tmp_path):
    """``allowed/models``, ``allowed/tables/k.csv`` and ``outside/{k.csv, secret}``."""
    root = tmp_path
    for d in ('allowed/models', 'allowed/tables', 'outside'):
        (root / d).mkdir(parents=True)
    (root / 'allowed/tables/k.csv').write_text(TABLE)
    (root / 'allowed/models/k.csv').write_text(TABLE)
    (root / 'outside/k.csv').write_text(TABLE)
    (root / 'outside/secret').write_text(SECRET * 3)
    return root


def _model_file(tree, stiffness, name='m.yaml', base=PAPER_CASE) -> Path:
    """A model file in ``allowed/models`` whose first mesh has ``stiffness``."""
    data = yaml.safe_load(base.read_text())
    data['meshes'][0]['stiffness'] = stiffness
    p = tree / 'allowed/models' / name
    p.write_text(yaml.safe_dump(data))
    return p


def _table(name):
    return {'kind': 'table', 'file': name}


def _refused(path, allowed, *expect):
    """The ModelError message of a confined load (one bounded line, each ``expect`` in it)."""
    with pytest.raises(ModelError) as exc:
        load_model(path, allowed_dirs=allowed)
    msg = str(exc.value)
    assert '\n' not in msg and len(msg) <= MAX_MESSAGE_CHARS, msg
    for e in expect:
        assert e in msg, msg
    return msg


@pytest.mark.parametrize('name', ['k.csv', '../tables/k.csv', '../../allowed/tables/k.csv',
                                  'TREE/allowed/tables/k.csv'])
def test_tables_inside_the_allowed_directory_load(tree, name):
    p = _model_file(tree, _table(name.replace('TREE', str(tree))))
    model = load_model(p, allowed_dirs=[tree / 'allowed'])
    assert type(model.meshes[0].stiffness).__name__ == 'TabulatedStiffness'
    assert model.meshes[0].stiffness.mean_N_per_m == pytest.approx(
        load_model(p).meshes[0].stiffness.mean_N_per_m)


@pytest.mark.parametrize('name', ['../../outside/k.csv', '../../allowed/../outside/k.csv',
                                  'TREE/outside/k.csv'])
def test_table_outside_is_refused_naming_key_and_resolved_path(tree, name):
    p = _model_file(tree, _table(name.replace('TREE', str(tree))))
    load_model(p)                      # not confined: it loads (a valid table)
    msg = _refused(p, [tree / 'allowed'], 'm.yaml: meshes[0].stiffness.file: = ',
                   f'resolves to {(tree / "outside/k.csv").resolve()}, outside the allowed '
                   f'directories ({(tree / "allowed").resolve()})')
    assert 'not opened' in msg


def test_models_own_directory_is_not_allowed_by_itself(tree):
    """allowed = allowed/tables: a table beside the model (allowed/models) is outside, and so
    is the model file."""
    p = _model_file(tree, _table('k.csv'))
    _refused(p, [tree / 'allowed/tables'], f'{p}: model file resolves to {p.resolve()}')
    d = yaml.safe_load(p.read_text())
    with pytest.raises(ModelError, match=r'meshes\[0\]\.stiffness\.file: .* outside'):
        model_from_dict(d, 'm.yaml', base_dir=p.parent, allowed_dirs=[tree / 'allowed/tables'])
    m = model_from_dict(d, 'm.yaml', base_dir=p.parent, allowed_dirs=[tree / 'allowed/tables',
                                                                      tree / 'allowed/models'])
    assert m.meshes[0].stiffness.mean_N_per_m > 0


def test_symlink_that_escapes_is_refused_and_one_that_comes_in_is_followed(tree):
    (tree / 'allowed/tables/link.csv').symlink_to(tree / 'outside/k.csv')
    (tree / 'allowed/tables/dir').symlink_to(tree / 'outside', target_is_directory=True)
    for name in ('../tables/link.csv', '../tables/dir/k.csv'):
        p = _model_file(tree, _table(name))
        _refused(p, [tree / 'allowed'], f"stiffness.file: = '{name}' resolves to "
                                         f'{(tree / "outside/k.csv").resolve()}, outside')
    (tree / 'outside/in.csv').symlink_to(tree / 'allowed/tables/k.csv')
    p = _model_file(tree, _table('../../outside/in.csv'))
    assert load_model(p, allowed_dirs=[tree / 'allowed']).meshes[0].stiffness.mean_N_per_m > 0


def test_symlinked_model_file_is_confined_by_its_target(tree):
    real = _model_file(tree, _table('/dev/null'), name='real.yaml')
    real.rename(tree / 'outside/real.yaml')
    (tree / 'allowed/models/m.yaml').symlink_to(tree / 'outside/real.yaml')
    _refused(tree / 'allowed/models/m.yaml', [tree / 'allowed'],
             f'm.yaml: model file resolves to {(tree / "outside/real.yaml").resolve()}, '
             'outside the allowed directories')


def test_symlink_loop_is_a_model_error(tree):
    (tree / 'allowed/tables/loop.csv').symlink_to(tree / 'allowed/tables/loop.csv')
    p = _model_file(tree, _table('../tables/loop.csv'))
    _refused(p, [tree / 'allowed'], 'm.yaml: meshes[0].stiffness.file: ', 'cannot be resolved')


@pytest.mark.parametrize('name', ['/etc/passwd', '../../../../../../../../etc/passwd'])
def test_etc_passwd_is_refused_before_it_is_read(tree, name):
    p = _model_file(tree, _table(name))
    msg = _refused(p, [tree / 'allowed'], 'meshes[0].stiffness.file: ',
                   f'resolves to {Path("/etc/passwd").resolve()}, outside the allowed '
                   'directories')
    assert 'header' not in msg and 'root:' not in msg     # never parsed as a table


def _refused_in_time(path, allowed, fifo) -> str:
    """The ModelError message of a confined load run in a thread; a load blocked on ``fifo``
    (a read of a FIFO without a writer blocks) fails the test, the FIFO opened for writing to
    free the thread."""
    out = {}

    def load():
        try:
            load_model(path, allowed_dirs=allowed)
        except ModelError as exc:
            out['msg'] = str(exc)

    t = threading.Thread(target=load, daemon=True)
    t.start()
    t.join(10.0)
    blocked = t.is_alive()
    if blocked:
        with open(fifo, 'w'):
            pass
        t.join(10.0)
    assert not blocked, f'the load blocked on the FIFO {fifo}'
    assert 'msg' in out, 'no ModelError'
    return out['msg']


def test_fifo_outside_is_refused_without_blocking(tree):
    fifo = tree / 'outside/fifo.csv'
    os.mkfifo(fifo)
    p = _model_file(tree, _table('../../outside/fifo.csv'))
    msg = _refused_in_time(p, [tree / 'allowed'], fifo)
    assert (f"stiffness.file: = '../../outside/fifo.csv' resolves to {fifo.resolve()}, outside "
            'the allowed directories') in msg


def test_model_file_that_is_a_fifo_outside_is_refused_without_blocking(tree):
    fifo = tree / 'outside/m.yaml'
    os.mkfifo(fifo)
    msg = _refused_in_time(fifo, [tree / 'allowed'], fifo)
    assert f'{fifo}: model file resolves to {fifo.resolve()}, outside' in msg


def test_load_tables_each_file_confined(tree):
    stiff = {'kind': 'load_tables', 'pinion_torque_N_m': 2000.0,
             'tables': [{'torque_N_m': 1000.0, 'file': '../tables/k.csv'},
                        {'torque_N_m': 3000.0, 'file': '../../outside/secret'}]}
    p = _model_file(tree, stiff)
    msg = _refused(p, [tree / 'allowed'], 'm.yaml: meshes[0].stiffness.tables[1].file: = '
                   "'../../outside/secret' resolves to", 'outside')
    assert 'SECRET' not in msg and 'header' not in msg
    stiff['tables'][1]['file'] = 'k.csv'
    model = load_model(_model_file(tree, stiff), allowed_dirs=[tree / 'allowed'])
    assert model.meshes[0].stiffness.torques_N_m == (1000.0, 3000.0)


def test_planetary_section_tables_confined(tree):
    """The stiffness of a planetary section is copied onto its generated meshes; their table
    files are confined too and named by the section's key."""
    data = yaml.safe_load((CONFIG / 'planetary_small.yaml').read_text())
    data['planetary']['ring_planet']['stiffness'] = {'kind': 'table',
                                                     'file': '../../outside/k.csv'}
    p = tree / 'allowed/models/p.yaml'
    p.write_text(yaml.safe_dump(data))
    assert load_model(p).is_drivetrain is False            # not confined: it loads
    _refused(p, [tree / 'allowed'], 'p.yaml: planetary.ring_planet.stiffness.file: = ',
             f'resolves to {(tree / "outside/k.csv").resolve()}, outside')


def test_several_allowed_directories_and_a_symlinked_allowed_directory(tree):
    (tree / 'alias').symlink_to(tree / 'allowed', target_is_directory=True)
    p = _model_file(tree, _table('../../outside/k.csv'))
    model = load_model(tree / 'alias/models/m.yaml',
                       allowed_dirs=[tree / 'elsewhere', str(tree / 'alias'), tree / 'outside'])
    assert model.meshes[0].stiffness.mean_N_per_m > 0
    _refused(p, [tree / 'elsewhere', tree / 'alias'], 'outside the allowed directories ('
             f'{(tree / "elsewhere").resolve()}, {(tree / "allowed").resolve()})')


@pytest.mark.parametrize('allowed, error, expect', [
    ([], ValueError, 'allowed_dirs is empty'),
    (['/tmp', ''], ValueError, r'allowed_dirs\[1\] is empty'),
    ('/tmp', TypeError, 'allowed_dirs must be a list of directories or None, not str'),
    ([3], TypeError, r'allowed_dirs\[0\] must be a path, not int'),
])
def test_bad_allowed_dirs_named(tree, allowed, error, expect):
    p = _model_file(tree, _table('k.csv'))
    with pytest.raises(error, match=expect):
        load_model(p, allowed_dirs=allowed)


def test_read_regular_refuses_fifo_directory_and_unfollowed_symlink(tree):
    """What a confined load reads with: regular files only, a FIFO refused without blocking
    (also inside the allowed directories), a symlink as the last part refused when the path
    was resolved (it appeared after the check)."""
    from gear_modal_ros.model.files import read_regular
    k = tree / 'allowed/tables/k.csv'
    fifo = tree / 'allowed/tables/fifo.csv'
    os.mkfifo(fifo)
    (tree / 'allowed/tables/link.csv').symlink_to(k)
    assert read_regular(k, 10) == TABLE.encode()[:11]
    assert read_regular(tree / 'allowed/tables/link.csv', 1 << 20) == TABLE.encode()
    assert read_regular(tree / 'allowed/tables/link.csv', 1 << 20, follow_symlinks=False) is None
    done = []
    t = threading.Thread(target=lambda: done.append(read_regular(fifo, 10)), daemon=True)
    t.start()
    t.join(10.0)
    if t.is_alive():
        with open(fifo, 'w'):
            pass
        pytest.fail('read_regular blocked on a FIFO')
    assert done == [None]
    assert read_regular(tree / 'allowed', 10) is None
    assert read_regular(tree / 'missing.csv', 10) is None
    p = _model_file(tree, _table('fifo.csv'), name='f.yaml')
    (tree / 'allowed/models/fifo.csv').symlink_to(fifo)
    _refused(p, [tree / 'allowed'], 'stiffness.file: stiffness table', 'not found (or not a '
             'regular file)')
