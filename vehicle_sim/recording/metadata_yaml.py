"""A fast reader for the plain block YAML of a rosbag2 metadata.yaml.

A batch replay parses one metadata.yaml per bag; libyaml's parser is C, but PyYAML resolves
and constructs every node in Python (~3 ms for the ~750 nodes of a node recording, most of
them the topics' QoS profiles). The recorders (vehicle_sim's writer, rosbag2's yaml-cpp)
write a small subset of YAML: block mappings and sequences (also the indentless `key:` /
`- item` style), one scalar per line, plain or single/double-quoted. `load` reads exactly
that subset line by line (~6x faster) and returns None for anything else (comments, flow
collections, anchors, tags, multi-line or escaped scalars, blank lines, tabs, non-ASCII,
bad indentation...), which the caller then loads with PyYAML: a document it takes gives what
yaml.load(..., SafeLoader) gives (test_metadata_yaml checks it against libyaml).

Plain scalars are resolved and constructed by PyYAML's own SafeLoader (YAML 1.1: 017 is
octal, yes/no are booleans...), once per distinct text; only str, int, float, bool and null
are taken (a timestamp or '=' makes the document PyYAML's).
"""
import re

import yaml

# one line: indent, an optional sequence entry, then `key:` (+ ' value') or a lone scalar
_LINE = re.compile(r'( *)(- )?(?:([A-Za-z_][A-Za-z0-9_./-]{0,127}):(?: (.+))?|(.+))\Z')
# a plain scalar with no YAML indicator anywhere (':', '#', quotes, brackets, '&', '*',
# '!', '|', '>', '%', '@' first...), single spaces inside, none at either end
_PLAIN = re.compile(r'(?:-(?=[0-9.])|[A-Za-z0-9_./+~=(])[A-Za-z0-9_./+~=()@,-]*'
                    r'(?: [A-Za-z0-9_./+~=()@,-]+)*\Z')
_NOT_PRINTABLE_ASCII = re.compile(r'[^\x20-\x7e\n]')      # libyaml refuses some, folds others
_STR = 'tag:yaml.org,2002:str'
_SCALAR_TAGS = frozenset((_STR, 'tag:yaml.org,2002:int', 'tag:yaml.org,2002:float',
                          'tag:yaml.org,2002:bool', 'tag:yaml.org,2002:null'))
_END = (-1, False, None, None, None)        # below every block: closes them all
_MAX_MEMO = 4096


class _NotPlainBlockYaml(Exception):
    """Outside the subset: PyYAML reads the document."""


_plain_memo = {}                # plain scalar text -> (tag, value): values are immutable
_safe = yaml.SafeLoader('')     # PyYAML's resolver and constructor, for plain scalars


def load(text):
    """The document of ``text`` as yaml.load(text, SafeLoader) gives it, or None where the
    text is not plain block YAML (then use yaml.load)."""
    try:
        return _document(text)
    except _NotPlainBlockYaml:
        return None


def _document(text):
    if not text.endswith('\n') or _NOT_PRINTABLE_ASCII.search(text):
        raise _NotPlainBlockYaml
    if len(_plain_memo) > _MAX_MEMO:
        _plain_memo.clear()
    lines = []                  # (indent, is sequence entry, key, value, lone scalar)
    for line in text[:-1].split('\n'):
        match = _LINE.match(line)
        if match is None:
            raise _NotPlainBlockYaml
        spaces, dash, key, value, scalar = match.groups()
        if dash is None and key is None:        # a continuation line, or garbage
            raise _NotPlainBlockYaml
        lines.append((len(spaces), dash is not None, key, value, scalar))
    if lines[0][:2] != (0, False):
        raise _NotPlainBlockYaml
    lines.append(_END)
    document, i = _mapping(lines, 0, 0)
    if i != len(lines) - 1:
        raise _NotPlainBlockYaml
    return document


def _mapping(lines, i, indent):
    """The block mapping whose keys are at column ``indent`` from line i (the first may be
    a sequence entry's `- key: ...`) -> (dict, next line)."""
    result = {}
    while True:
        _, _, key, value, _ = lines[i]
        key = _plain(key, key=True)
        if value is not None:
            result[key], i = _scalar(value), i + 1
        else:
            result[key], i = _block_value(lines, i + 1, indent)
        at, dash = lines[i][:2]
        if at < indent:
            return result, i
        if at > indent or dash:                 # a continuation, or '-' in a mapping
            raise _NotPlainBlockYaml


def _block_value(lines, i, indent):
    """The value of a `key:` at column ``indent`` that has none on its line: a sequence
    (indented or not), a more indented mapping, else null."""
    at, dash = lines[i][:2]
    if dash and at >= indent:
        return _sequence(lines, i, at)
    if not dash and at > indent:
        return _mapping(lines, i, at)
    return None, i


def _sequence(lines, i, indent):
    """The block sequence whose '- ' are at column ``indent`` from line i -> (list, next)."""
    result = []
    while True:
        _, _, key, _, scalar = lines[i]
        if key is not None:
            item, i = _mapping(lines, i, indent + 2)
        else:
            item, i = _scalar(scalar), i + 1
        result.append(item)
        at, dash = lines[i][:2]
        if at > indent:                         # a continuation, or a stray deeper line
            raise _NotPlainBlockYaml
        if not dash or at < indent:
            return result, i


def _scalar(text):
    """A value written on its line: quoted (no escapes), [] / {}, or plain."""
    first = text[0]
    if first == "'":
        inner = text[1:-1]
        if len(text) < 2 or text[-1] != "'" or "'" in inner.replace("''", ''):
            raise _NotPlainBlockYaml
        return inner.replace("''", "'")
    if first == '"':
        inner = text[1:-1]
        if len(text) < 2 or text[-1] != '"' or '"' in inner or '\\' in inner:
            raise _NotPlainBlockYaml
        return inner
    if text == '[]':
        return []
    if text == '{}':
        return {}
    return _plain(text)


def _plain(text, key=False):
    """A plain scalar as SafeLoader resolves and constructs it (a key must be a string)."""
    known = _plain_memo.get(text)
    if known is None:
        if not _PLAIN.match(text):
            raise _NotPlainBlockYaml
        tag = _safe.resolve(yaml.ScalarNode, text, (True, False))
        if tag not in _SCALAR_TAGS:
            raise _NotPlainBlockYaml
        value = _safe.yaml_constructors[tag](_safe, yaml.ScalarNode(tag, text))
        known = _plain_memo[text] = (tag, value)
    if key and known[0] != _STR:
        raise _NotPlainBlockYaml
    return known[1]
