"""YAML reading for configs: strict, and every value remembers its line.

:func:`load_yaml` reads one file with :class:`ConfigLoader`, a PyYAML
``SafeLoader`` that

- reads ``2.7e9``, ``1e-3`` and ``5E6`` as floats (YAML 1.1, which PyYAML
  implements, reads them as strings);
- rejects duplicate keys, naming the lines of both occurrences;
- rejects keys that are not strings (``on:`` would silently become ``True``);
- returns :class:`LineDict` / :class:`LineList` containers that record the
  file and line of each key and item, so that a later error can say
  ``file:line: dotted.key: ...``.

Every problem raises :class:`wtftc.errors.ConfigError` (missing file, not
UTF-8, YAML syntax error with its line, empty file, top level that is not a
mapping); duplicate and non-string keys are all collected before raising.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from wtftc.errors import ConfigError

__all__ = ["ConfigLoader", "LineDict", "LineList", "load_yaml", "loads_yaml", "origin_of", "to_plain"]


class LineDict(dict):
    """A ``dict`` that remembers where each key was written.

    Attributes
    ----------
    source : str
        File the mapping came from.
    line : int
        1-based line of the mapping itself.
    origins : dict
        key -> (source, line) of that key (a merged mapping keeps each key's
        own file).
    """

    source: str = "<string>"
    line: int = 1

    def __init__(self, *args: Any, source: str = "<string>", line: int = 1, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self.source = source
        self.line = line
        self.origins: dict[Any, tuple[str, int]] = {}


class LineList(list):
    """A ``list`` that remembers the line of each item (see :class:`LineDict`)."""

    def __init__(self, *args: Any, source: str = "<string>", line: int = 1):
        super().__init__(*args)
        self.source = source
        self.line = line
        self.origins: list[tuple[str, int]] = []


# YAML 1.2 floats that YAML 1.1 misses: an exponent without a dot (1e-3, 5E6,
# 2.7e9 is already matched by 1.1 only with a signed exponent "2.7e+9").
_FLOAT_RE = re.compile(
    r"""^(?:[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+
        |[-+]?\.[0-9_]+(?:[eE][-+]?[0-9]+)?)$""",
    re.X,
)


class _ConfigConstruction:
    """The construction both loaders share: line records, duplicate and non-string keys."""

    source: str
    problems: list[str]

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> LineDict:  # type: ignore[override]
        if not isinstance(node, yaml.MappingNode):  # pragma: no cover - PyYAML guarantees it
            raise yaml.constructor.ConstructorError(
                None, None, f"expected a mapping, found {node.id}", node.start_mark
            )
        self.flatten_mapping(node)  # YAML merge keys (<<)
        out = LineDict(source=self.source, line=node.start_mark.line + 1)
        for key_node, value_node in node.value:
            line = key_node.start_mark.line + 1
            key = self.construct_object(key_node, deep=True)
            if not isinstance(key, str):
                self.problems.append(
                    f"{self.source}:{line}: {key!r}: key is not a string "
                    f"(got {type(key).__name__} {key!r}; expected a name; quote it if meant)"
                )
                continue
            if key in out:
                first = out.origins[key][1]
                self.problems.append(
                    f"{self.source}:{line}: {key}: duplicate key (first at line {first}; "
                    "expected each key once)"
                )
                continue
            out[key] = self.construct_object(value_node, deep=True)
            out.origins[key] = (self.source, line)
        return out

    def construct_sequence(self, node: yaml.SequenceNode, deep: bool = False) -> LineList:  # type: ignore[override]
        out = LineList(source=self.source, line=node.start_mark.line + 1)
        for child in node.value:
            out.append(self.construct_object(child, deep=True))
            out.origins.append((self.source, child.start_mark.line + 1))
        return out


def _construct_map(loader: _ConfigConstruction, node: yaml.MappingNode) -> LineDict:
    return loader.construct_mapping(node, deep=True)


def _construct_seq(loader: _ConfigConstruction, node: yaml.SequenceNode) -> LineList:
    return loader.construct_sequence(node, deep=True)


class ConfigLoader(_ConfigConstruction, yaml.SafeLoader):
    """SafeLoader with YAML 1.2 floats, duplicate-key detection and line records."""

    def __init__(self, stream: Any, source: str = "<string>"):
        yaml.SafeLoader.__init__(self, stream)
        self.source = source
        self.problems = []


try:  # PyYAML built with libyaml (its wheels are)
    from yaml.cyaml import CParser as _CParser
except ImportError:  # pragma: no cover
    _CParser = None


if _CParser is not None:

    class _FastConfigLoader(_ConfigConstruction, _CParser, yaml.constructor.SafeConstructor,
                            yaml.resolver.Resolver):
        """:class:`ConfigLoader` on libyaml's parser (several times faster to read a config).

        The same constructors and resolvers, so the same data with the same line records; any
        error is re-read by :class:`ConfigLoader`, whose messages are the ones reported."""

        def __init__(self, stream: Any, source: str = "<string>"):
            _CParser.__init__(self, stream)
            yaml.constructor.SafeConstructor.__init__(self)
            yaml.resolver.Resolver.__init__(self)
            self.source = source
            self.problems = []
else:  # pragma: no cover - PyYAML without libyaml
    _FastConfigLoader = None

for _loader in (ConfigLoader, _FastConfigLoader):
    if _loader is not None:
        _loader.add_constructor("tag:yaml.org,2002:map", _construct_map)
        _loader.add_constructor("tag:yaml.org,2002:seq", _construct_seq)
        _loader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_RE, list("-+0123456789."))


def loads_yaml(text: str, source: str = "<string>") -> LineDict:
    """Parse YAML text whose top level must be a mapping.

    Parameters
    ----------
    text : str
        The YAML document.
    source : str
        Name used in messages (usually the file path).

    Returns
    -------
    LineDict
        The mapping, with line records.

    Raises
    ------
    ConfigError
        Syntax error, duplicate or non-string keys, empty document, or a top
        level that is not a mapping.
    """
    if _FastConfigLoader is not None:  # libyaml first; anything but clean data is re-read below
        try:
            fast = _FastConfigLoader(text, source=source)
            try:
                data = fast.get_single_data()
            finally:
                fast.dispose()
        except Exception:  # noqa: BLE001 - the pure-Python loader reports it
            pass
        else:
            if not fast.problems and isinstance(data, dict):
                return data
    try:
        loader = ConfigLoader(text, source=source)
        try:
            data = loader.get_single_data()
        finally:
            loader.dispose()
    except yaml.reader.ReaderError as exc:  # a character YAML does not allow (control codes ...)
        line = text.count("\n", 0, max(0, int(exc.position))) + 1
        ch = chr(exc.character) if isinstance(exc.character, int) else exc.character
        raise ConfigError([f"{source}:{line}: not YAML text: {exc.reason} ({ch!r}) "
                           f"at character {exc.position} (expected printable text)"]) from None
    except RecursionError:
        raise ConfigError([f"{source}:1: YAML nested too deeply (expected a config of a few levels)"]) from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else 1
        what = " ".join(s for s in (exc.context, exc.problem) if s)
        cm = exc.context_mark
        if cm is not None and mark is not None and cm.line != mark.line:
            what += f" (the construct started at line {cm.line + 1})"
        if "found character '\\t'" in what:
            what += " (YAML indentation must use spaces, not tabs)"
        raise ConfigError([f"{source}:{line}: YAML syntax error: {what}"]) from None
    except yaml.YAMLError as exc:  # other unmarked errors
        raise ConfigError([f"{source}:1: YAML error: {exc}"]) from None
    if loader.problems:
        raise ConfigError(loader.problems)
    if data is None:
        raise ConfigError([f"{source}:1: empty file (expected a mapping of keys, e.g. 'name: ...')"])
    if not isinstance(data, dict):
        names = ((list, "a list"), (bool, "a boolean"), (str, "a string"), ((int, float), "a number"))
        kind = next((w for t, w in names if isinstance(data, t)), f"a {type(data).__name__}")
        if not isinstance(data, list):
            kind += f" ({data!r:.40})"
        raise ConfigError([f"{source}:1: top level is {kind} (expected a mapping of keys)"])
    return data


def load_yaml(path: str | Path) -> LineDict:
    """Read a YAML config file; see :func:`loads_yaml`.

    Raises
    ------
    ConfigError
        Also for a missing file, a folder, or a file that is not UTF-8 text.
    """
    p = Path(path)
    src = str(path)
    if not p.exists():
        raise ConfigError([f"{src}: file not found"])
    if p.is_dir():
        raise ConfigError([f"{src}: is a folder (expected a YAML file)"])
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError([f"{src}: not UTF-8 text ({exc.reason} at byte {exc.start})"]) from None
    except OSError as exc:
        raise ConfigError([f"{src}: cannot read ({exc.strerror})"]) from None
    return loads_yaml(text, source=src)


def origin_of(data: Any, loc: tuple[Any, ...]) -> tuple[str, int] | None:
    """File and line where the value at key path ``loc`` was written.

    Follows ``loc`` as far as the data goes and returns the origin of the
    deepest key found (so a missing key reports the line of its parent).
    """
    best: tuple[str, int] | None = None
    if isinstance(data, (LineDict, LineList)):
        best = (data.source, data.line)
    node = data
    for key in loc:
        if isinstance(node, LineDict) and key in node:
            best = node.origins.get(key, best)
            node = node[key]
        elif isinstance(node, LineList) and isinstance(key, int) and 0 <= key < len(node):
            best = node.origins[key] if key < len(node.origins) else best
            node = node[key]
        else:
            break
    return best


def to_plain(data: Any) -> Any:
    """Deep copy into plain ``dict`` / ``list`` (drops line records)."""
    if isinstance(data, dict):
        return {k: to_plain(v) for k, v in data.items()}
    if isinstance(data, list):
        return [to_plain(v) for v in data]
    return data
