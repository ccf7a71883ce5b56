"""recording.metadata_yaml (the fast reader of metadata.yaml's plain block YAML) gives what
PyYAML's SafeLoader gives, or declines: the sample bags, documents written in the recorders'
styles, and those documents damaged line by line."""
import math
import random
from pathlib import Path

import pytest
import yaml

from vehicle_sim.recording import metadata_yaml
from vehicle_sim.recording.writer import SAFE_LOADER, read_metadata

BAGS = Path(__file__).resolve().parents[1] / 'bags'

# scalars as the recorders write them, and ones YAML 1.1 reads as something else, or that
# are outside the fast reader's subset
PLAIN = ['keep_last', '/vehicle/cmd/steering', 'std_msgs/msg/Float64', 'cdr', '', 'mcap',
         'x86_64 znver3+12eeeaba glibc-2.36', '9223372036', '854775807', 'RIHS01_705ba9c3d1a09df4']
TRICKY = ['-1', '+1', '017', '0x1F', '1_000', '0.002', '-.inf', '.nan', '1e3', 'true', 'False',
          'yes', 'off', 'null', '~', '=', '2024-01-01', '12:30', "it's", 'a: b', 'a #b', '# c',
          '- x', '[0.0, 0.0, 0.0]', '{}', '[]', '"q"', 'a  b', ' lead', 'trail ', '@at', '&a',
          '*a', '!tag', '|', '>', '%', '?', 'tab\there', 'caf\u00e9']
KEYS = ['name', 'type', 'depth', 'vehicle_sim.step', 'x-y', '_k']
TRICKY_KEYS = ['true', 'null', '1', 'on', 'a b', '<<', 'k:', '-k']


def same(a, b):
    """Equal, and of the same types all the way down (True is not 1, nan is nan)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, dict):
        return list(a) == list(b) and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and math.isnan(a):
        return math.isnan(b)
    return a == b


def check(text):
    """The fast reader's document is libyaml's, or it declined. Returns whether it took it."""
    fast = metadata_yaml.load(text)
    if fast is None:
        return False
    try:
        reference = yaml.load(text, Loader=SAFE_LOADER)
    except yaml.YAMLError as err:
        pytest.fail(f'took a document libyaml refuses ({err}):\n{text}')
    assert same(fast, reference), text
    return True


def _pick(rng, usual, tricky):
    return rng.choice(tricky if rng.random() < 0.01 else usual)


def _tree(rng, depth=0):
    if depth > 3 or rng.random() < 0.3:
        return rng.choice([_pick(rng, PLAIN, TRICKY), rng.randint(-5, 10 ** 12), rng.random(),
                           None, rng.random() < 0.5, [], {}])
    if rng.random() < 0.4:        # (a list in a list, '- - x', is not in the subset)
        return [x if not isinstance(x, list) else rng.random()
                for x in (_tree(rng, depth + 1) for _ in range(rng.randint(1, 3)))]
    return {_pick(rng, KEYS, TRICKY_KEYS): _tree(rng, depth + 1) for _ in range(rng.randint(1, 4))}


def _yaml_cpp_style(value, indent=0):
    """Lines as yaml-cpp (rosbag2) writes them: indented sequences, double quotes."""
    pad = ' ' * indent
    lines = []
    for key, item in value.items():
        if isinstance(item, dict) and item:
            lines += [f'{pad}{key}:'] + _yaml_cpp_style(item, indent + 2)
        elif isinstance(item, list) and item:
            lines.append(f'{pad}{key}:')
            for element in item:
                if isinstance(element, dict) and element:
                    sub = _yaml_cpp_style(element, indent + 4)
                    lines.append(f'{pad}  - {sub[0].lstrip()}')
                    lines += sub[1:]
                else:
                    lines.append(f'{pad}  - "{element}"')
        else:
            lines.append(f'{pad}{key}: "{item}"' if isinstance(item, str) else f'{pad}{key}: {item}')
    return lines


def _documents(rng, n):
    for _ in range(n):
        tree = {'info': {'topics': [_tree(rng) for _ in range(3)]}, 'more': _tree(rng)}
        yield yaml.dump(tree, default_flow_style=False, sort_keys=rng.random() < 0.5,
                        width=1 << 16)
        yield yaml.dump(tree, default_flow_style=False, width=40, indent=rng.choice([2, 4]))
        yield '\n'.join(_yaml_cpp_style(tree)) + '\n'


def _damaged(rng, text):
    """The text with one line changed: re-indented, a character dropped or added, or lines
    duplicated / swapped / joined / split."""
    lines = text.split('\n')
    i = rng.randrange(len(lines))
    line, how = lines[i], rng.randrange(6)
    if how == 0:
        lines[i] = ' ' * rng.randint(0, 6) + line.lstrip(' ')
    elif how == 1 and line:
        at = rng.randrange(len(line))
        lines[i] = line[:at] + line[at + 1:]
    elif how == 2:
        at = rng.randint(0, len(line))
        lines[i] = line[:at] + rng.choice(" :-#'\"[]{}&*!|>%@?,\t\r~=") + line[at:]
    elif how == 3:
        lines.insert(i, line)
    elif how == 4 and i + 1 < len(lines):
        lines[i], lines[i + 1] = lines[i + 1], lines[i]
    else:
        lines[i] = line + rng.choice(['', ' ', '  x', ': y', ' - z']) + rng.choice(['', '\n'])
    return '\n'.join(lines)


def test_sample_bags_are_read_as_libyaml_reads_them():
    taken = {bag.name: check((bag / 'metadata.yaml').read_text(encoding='utf-8'))
             for bag in sorted(BAGS.iterdir())}
    # the node's and the vehicle_sim writer's bags are read fast (the rosbags-written one
    # folds a long line: PyYAML's)
    assert taken == {'ecu_commands': False, 'node_closed_loop': True, 'step_steer': True}


def test_read_metadata_is_libyamls(tmp_path):
    for bag in sorted(BAGS.iterdir()):
        text = (bag / 'metadata.yaml').read_text(encoding='utf-8')
        assert same(read_metadata(bag), yaml.load(text, Loader=SAFE_LOADER)['rosbag2_bagfile_information'])
    (tmp_path / 'metadata.yaml').write_text('rosbag2_bagfile_information: 3\n')
    assert read_metadata(tmp_path) == {}


def test_written_documents_and_their_damage():
    rng = random.Random(20250716)
    taken = damaged_taken = 0
    for text in _documents(rng, 300):
        taken += check(text)
        for _ in range(10):
            damaged_taken += check(_damaged(rng, text))
    assert taken > 300 and damaged_taken > 1000      # the fast path is exercised


def test_outside_the_subset_is_declined():
    for text in ['a: 1', 'a: 1 # c\n', 'a: [1, 2]\n', 'a: &x 1\nb: *x\n', 'a: !!str 1\n',
                 'a: |\n  x\n', 'a: "x\\ty"\n', '---\na: 1\n', 'a: 1\n\nb: 2\n', 'a:\n\tb: 1\n',
                 'a: b\n  c\n', 'a: 2001-12-14\n', '- a\n', 'a: caf\u00e9\n', 'a: 1\r\n',
                 'true: 1\n', 'a:  1\n']:
        assert metadata_yaml.load(text) is None, text
