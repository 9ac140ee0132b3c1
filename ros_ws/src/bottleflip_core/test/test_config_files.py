"""config_files: the packaged config lookup and the deep merge of a user's file."""
import os

from bottleflip_core import config_files as cf


def test_merge_replaces_leaves_merges_mappings_and_copies():
    base = {'a': {'x': 1, 'y': [1, 2]}, 'b': 2}
    over = {'a': {'y': [3]}, 'c': {'z': 4}}
    out = cf.merge_mappings(base, over)
    assert out == {'a': {'x': 1, 'y': [3]}, 'b': 2, 'c': {'z': 4}}
    out['a']['x'] = 99
    out['c']['z'] = 99
    assert base['a']['x'] == 1 and over['c']['z'] == 4     # inputs untouched


def test_packaged_config_found_beside_the_source_and_missing_is_none():
    import bottleflip_core.scenario as sc_mod
    p = cf.packaged_config_path('bottleflip_core', sc_mod.__file__, 'default_scenario.yaml')
    assert p is not None and os.path.isfile(p) and p.endswith(os.path.join('config', 'default_scenario.yaml'))
    assert cf.packaged_config_path('bottleflip_core', sc_mod.__file__, 'no_such_file.yaml') is None
