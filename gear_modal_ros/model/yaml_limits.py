"""A size-, alias- and depth-limited YAML reader whose errors never quote the input.

:func:`load_yaml` reads one YAML document with :class:`yaml.SafeLoader` semantics, within
limits that keep a hostile or mistaken file (a "billion laughs" alias bomb, thousands of nested
brackets, a multi-gigabyte file, ``/etc/passwd``) from costing memory, time or a traceback:

- ``max_bytes``: the input is refused when longer (a file is read no further than that);
- ``max_depth``: nesting of sequences and mappings (no ``RecursionError`` from the composer);
- ``max_aliases``: ``*alias`` references in the document; an alias to an anchor that is still
  open (a recursive structure) is refused whatever the limit;
- ``max_nodes``: nodes of the document with every alias expanded, counted as the document is
  composed, so an alias bomb is refused long before anything is expanded.

The parser is libyaml's when PyYAML has it (about four times faster), else PyYAML's own;
composition (where the limits are counted) and construction are PyYAML's.

Numbers: a plain scalar that YAML 1.2 (and JSON) reads as a float, such as ``1e-1``, ``1E8``
or ``2.5e8``, is a float here too; PyYAML's YAML 1.1 rules would give the strings ``'1e-1'``
and ``'2.5e8'`` (they need a dot and a signed exponent). Everything else resolves as in
:class:`yaml.SafeLoader`.

Every problem raises ``error`` (default :class:`~gear_modal_ros.errors.ModelError`) with a
one-line message ``what: reason`` of bounded length that gives line and column but never the
text of the input; a FIFO or device is refused without blocking (:func:`~.files.read_regular`).
The module depends only on PyYAML, :mod:`gear_modal_ros.errors` and the standard-library
:mod:`.files`, so other layers (the settings files of :mod:`gear_modal_ros.io`) can reuse it
with their own error class.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

import yaml
from yaml.composer import Composer
from yaml.constructor import SafeConstructor
from yaml.events import AliasEvent, MappingStartEvent, SequenceStartEvent
from yaml.resolver import Resolver

from ..errors import GearModalError, ModelError
from .files import read_regular

__all__ = ['load_yaml', 'LimitedSafeLoader', 'MAX_BYTES', 'MAX_DEPTH', 'MAX_ALIASES',
           'MAX_NODES', 'MAX_REASON_CHARS', 'FLOAT_PATTERN', 'value_kind']

MAX_BYTES = 1 << 20          # 1 MiB: a model or settings file is a few kB
MAX_DEPTH = 64               # a model nests about 6 levels deep
MAX_ALIASES = 100
MAX_NODES = 200_000          # with aliases expanded
MAX_REASON_CHARS = 160       # of the parser's own reason, in a message

#: Plain scalars read as floats: YAML 1.1 floats plus the YAML 1.2 / JSON forms without a dot
#: or without an exponent sign (``1e-1``, ``1E8``, ``2.5e8``), underscores as in YAML 1.1.
FLOAT_PATTERN = re.compile(r'''^(?:
      [-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+
    | [-+]?(?:[0-9][0-9_]*)\.[0-9_]*
    | [-+]?\.[0-9][0-9_]*(?:[eE][-+]?[0-9]+)?
    | [-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+\.[0-9_]*
    | [-+]?\.(?:inf|Inf|INF)
    | \.(?:nan|NaN|NAN))$''', re.VERBOSE)


class _Refused(Exception):
    """A limit was hit while composing (carries the reason; turned into ``error``)."""


class _LimitedComposer(Composer):
    """PyYAML's composer counting depth, aliases and expanded nodes as it composes."""

    def __init__(self, max_depth=MAX_DEPTH, max_aliases=MAX_ALIASES, max_nodes=MAX_NODES):
        super().__init__()
        self.max_depth, self.max_aliases, self.max_nodes = max_depth, max_aliases, max_nodes
        self._depth = self._aliases = 0
        self._sizes: dict = {}       # id(node) -> node count with aliases expanded
        self._open: set = set()      # anchors whose node is still being composed

    def compose_node(self, parent, index):
        """Compose one node, refusing it when a limit is exceeded."""
        if self.check_event(AliasEvent):
            return self._alias_node()
        event = self.peek_event()
        anchor = getattr(event, 'anchor', None)
        nested = isinstance(event, (SequenceStartEvent, MappingStartEvent))
        self._depth += nested
        if self._depth > self.max_depth:
            raise _Refused(f'nested more than {self.max_depth} levels deep '
                           f'(line {event.start_mark.line + 1})')
        self._open.add(anchor)
        node = super().compose_node(parent, index)
        self._open.discard(anchor)
        self._depth -= nested
        children = (node.value if isinstance(node, yaml.SequenceNode) else
                    [n for kv in node.value for n in kv] if isinstance(node, yaml.MappingNode)
                    else [])
        size = 1 + sum(self._sizes.get(id(c), 1) for c in children)
        self._sizes[id(node)] = size
        if size > self.max_nodes:
            raise _Refused(f'more than {self.max_nodes} values with aliases expanded '
                           f'(line {event.start_mark.line + 1})')
        return node

    def _alias_node(self):
        """The node an ``*alias`` refers to, counted against ``max_aliases``."""
        event = self.peek_event()
        self._aliases += 1
        if self._aliases > self.max_aliases:
            raise _Refused(f'more than {self.max_aliases} aliases (line '
                           f'{event.start_mark.line + 1})')
        if event.anchor in self._open:
            raise _Refused(f'recursive alias (line {event.start_mark.line + 1}): an alias '
                           'inside the node its anchor names')
        return super().compose_node(None, None)


if yaml.__with_libyaml__:
    from yaml.cyaml import CParser

    class LimitedSafeLoader(_LimitedComposer, CParser, SafeConstructor, Resolver):
        """Safe loader with the limits of :func:`load_yaml` (libyaml's parser, about four
        times faster than PyYAML's; composition and construction as in PyYAML).

        Parameters
        ----------
        stream : str
            The YAML text.
        max_depth, max_aliases, max_nodes : int
            The limits of :func:`load_yaml`.
        """

        def __init__(self, stream, max_depth=MAX_DEPTH, max_aliases=MAX_ALIASES,
                     max_nodes=MAX_NODES):
            CParser.__init__(self, stream)
            SafeConstructor.__init__(self)
            Resolver.__init__(self)
            _LimitedComposer.__init__(self, max_depth, max_aliases, max_nodes)
else:                                    # pragma: no cover - PyYAML without libyaml
    from yaml.parser import Parser
    from yaml.reader import Reader
    from yaml.scanner import Scanner

    class LimitedSafeLoader(Reader, Scanner, Parser, _LimitedComposer, SafeConstructor,
                            Resolver):
        """Safe loader with the limits of :func:`load_yaml` (PyYAML's pure-Python parser).

        Parameters
        ----------
        stream : str
            The YAML text.
        max_depth, max_aliases, max_nodes : int
            The limits of :func:`load_yaml`.
        """

        def __init__(self, stream, max_depth=MAX_DEPTH, max_aliases=MAX_ALIASES,
                     max_nodes=MAX_NODES):
            Reader.__init__(self, stream)
            Scanner.__init__(self)
            Parser.__init__(self)
            SafeConstructor.__init__(self)
            Resolver.__init__(self)
            _LimitedComposer.__init__(self, max_depth, max_aliases, max_nodes)


def _add_float_resolver(cls):
    """Replace the YAML 1.1 float resolver of ``cls`` by :data:`FLOAT_PATTERN`."""
    tag = 'tag:yaml.org,2002:float'
    cls.yaml_implicit_resolvers = {
        ch: [(t, rx) for t, rx in lst if t != tag]
        for ch, lst in Resolver.yaml_implicit_resolvers.items()}
    cls.add_implicit_resolver(tag, FLOAT_PATTERN, list('-+0123456789.'))


_add_float_resolver(LimitedSafeLoader)


def load_yaml(source, what: str | None = None, *, error: type = ModelError,
              mapping: bool = True, max_bytes: int = MAX_BYTES, max_depth: int = MAX_DEPTH,
              max_aliases: int = MAX_ALIASES, max_nodes: int = MAX_NODES):
    """Read one YAML document within size, depth and alias limits.

    Parameters
    ----------
    source : os.PathLike or str or bytes
        A path object (:class:`pathlib.Path`, any ``os.PathLike``): the file to read. A
        ``str`` or ``bytes``: the YAML text itself (never taken as a file name).
    what : str or None, default None
        Name of the input for messages (None: the file name, or ``<text>``).
    error : type, default ModelError
        The :class:`~gear_modal_ros.errors.GearModalError` subclass to raise.
    mapping : bool, default True
        Require a mapping at the top level (an empty document gives ``{}``); else any value
        (an empty document gives None).
    max_bytes : int, default 1 MiB
        Longest input accepted, in bytes (UTF-8).
    max_depth : int, default 64
        Deepest nesting of sequences and mappings.
    max_aliases : int, default 100
        Most ``*alias`` references.
    max_nodes : int, default 200000
        Most nodes with every alias expanded.

    Returns
    -------
    object
        The document (a ``dict`` when ``mapping``).

    Raises
    ------
    GearModalError
        ``error``, one line ``what: reason``: the file is missing or unreadable, too large,
        not UTF-8, not valid YAML (with line and column, never the text), over a limit, or
        not a mapping when one is required.
    """
    if not (isinstance(error, type) and issubclass(error, GearModalError)):
        raise TypeError('error must be a GearModalError subclass')
    text, what = _read_source(source, what, error, max_bytes)
    loader = None
    try:
        loader = LimitedSafeLoader(text, max_depth, max_aliases, max_nodes)
        data = loader.get_single_data()
    except _Refused as exc:
        raise error(f'{what}: refused YAML: {exc}') from None
    except yaml.YAMLError as exc:
        raise error(f'{what}: not valid YAML: {_yaml_reason(exc)}') from None
    except RecursionError:
        raise error(f'{what}: refused YAML: nested too deeply') from None
    except (ValueError, OverflowError, TypeError) as exc:
        # constructors of !!float, !!timestamp, huge integers ... raise plain errors
        raise error(f'{what}: not valid YAML: a value cannot be constructed ({type(exc).__name__}'
                    '; an explicit !!tag that does not fit, an impossible date or an integer '
                    'of more than 4300 digits)') from None
    finally:
        if loader is not None:
            loader.dispose()
    if mapping:
        if data is None:
            return {}
        if not isinstance(data, dict):
            raise error(f'{what}: not a YAML mapping (the document is {value_kind(data)}; '
                        'expected a mapping of "key: value" lines)')
    return data


def _read_source(source, what, error, max_bytes: int) -> tuple:
    """(text, what) of a path or a text, refusing a too large or non-UTF-8 input."""
    if isinstance(source, (str, bytes)):
        raw = source.encode('utf-8', 'surrogatepass') if isinstance(source, str) else source
        what = what or '<text>'
    elif isinstance(source, os.PathLike):
        p = Path(source)
        what = what or p.name
        try:
            raw = read_regular(p, max_bytes)
        except OSError as exc:
            raise error(f'{what}: cannot read: {exc.strerror or type(exc).__name__}') from None
        if raw is None:
            raise error(f'{what}: file not found (or not a regular file)')
    else:
        raise TypeError(f'source must be a path object, str or bytes, not '
                        f'{type(source).__name__}')
    if len(raw) > max_bytes:
        raise error(f'{what}: refused YAML: larger than {max_bytes} bytes')
    try:
        return raw.decode('utf-8-sig'), what
    except UnicodeDecodeError as exc:
        raise error(f'{what}: not a UTF-8 text file (byte {exc.start + 1} is not UTF-8)'
                    ) from None


def _yaml_reason(exc: yaml.YAMLError) -> str:
    """The parser's reason with line and column, without the snippet of the input it quotes."""
    if isinstance(exc, yaml.MarkedYAMLError):
        parts = [p for p in (exc.context, exc.problem) if p]
        reason = _bounded(': '.join(parts) or type(exc).__name__)
        mark = exc.problem_mark or exc.context_mark
        if mark is not None:
            reason += f' (line {mark.line + 1}, column {mark.column + 1})'
        return reason
    if isinstance(exc, yaml.reader.ReaderError):
        char = exc.character
        code = f' #x{char:04x}' if isinstance(char, int) else ''
        return f'unacceptable character{code} at position {exc.position + 1}'
    return type(exc).__name__


def _bounded(text: str, limit: int = MAX_REASON_CHARS) -> str:
    """``text`` on one line, at most ``limit`` characters."""
    text = ' '.join(str(text).split())
    return text if len(text) <= limit else text[:limit - 3] + '...'


def value_kind(data) -> str:
    """'text', 'a list', 'a mapping', 'a number' ... for a YAML value, in messages (never the
    value itself)."""
    if isinstance(data, str):
        return 'text'
    if isinstance(data, list):
        return 'a list'
    if isinstance(data, dict):
        return 'a mapping'
    if isinstance(data, bool):
        return 'a boolean'
    if isinstance(data, (int, float)):
        return 'a number'
    return 'nothing' if data is None else f'a {type(data).__name__}'
