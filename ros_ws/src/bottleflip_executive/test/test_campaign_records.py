"""Record format, CSV/JSONL round trip and summary statistics of campaigns."""
import json
import math

import numpy as np
import pytest

from bottleflip_executive import campaign


def _rec(i, ok, landing, reason=''):
    return {'version': 1, 'index': i, 'seed': i, 'profile': 'iiwa7', 'target': [1.5, 0.0, 0.0],
            'target_distance_m': 1.5, 'target_azimuth_deg': 0.0, 'success': ok, 'phase': 'done' if ok else 'landing',
            'failure_reason': reason, 'outcome': {'landing_error': landing, 'tilt': 0.01, 'flip_angle': 2 * math.pi,
                                                   'settle_time': 0.5, 'flight_time': 0.7},
            'release_planned': {'p_WBcm': [0.5, 0, 0.5], 'v_WBcm': [2, 0, 1], 'w_WB': [0, 8, 0]},
            'release_actual': {'p_WBcm': [0.501, 0, 0.5], 'v_WBcm': [2, 0, 1.02], 'w_WB': [0, 8.1, 0]},
            'plan': {'solve_time': 0.4}, 'wall_time_s': 10.0, 'sim_time_s': 12.0}


def test_round_trip_and_summary(tmp_path):
    recs = [_rec(0, True, 0.01), _rec(1, True, 0.03), _rec(2, False, 0.2, 'fell_over')]
    for r in recs:
        r['release_error'] = campaign.release_error(r['release_planned'], r['release_actual'])
    paths = campaign.write_records(recs, str(tmp_path))
    back = campaign.read_records(paths['jsonl'])
    assert back == json.loads(json.dumps(recs))
    lines = open(paths['csv']).read().splitlines()
    assert len(lines) == 4 and lines[0].startswith('index,seed,profile')
    s = campaign.summarize(back)
    assert s['throws'] == 3 and s['successes'] == 2
    assert abs(s['success_rate'] - 2 / 3) < 1e-12
    assert s['failure_reasons'] == {'fell_over': 1}
    assert abs(s['landing_error_m']['median'] - 0.03) < 1e-12
    assert abs(s['release_position_error_m']['median'] - 0.001) < 1e-9
    assert abs(s['release_velocity_error_m_s']['max'] - 0.02) < 1e-9


def test_target_sampling_stays_in_region():
    rng = np.random.default_rng(0)
    region = {'distance_m': (1.2, 1.8), 'azimuth_deg': (-30, 30), 'height_m': (0.0, 0.0)}
    pts = np.array([campaign.sample_target(rng, region) for _ in range(500)])
    d = np.hypot(pts[:, 0], pts[:, 1])
    az = np.degrees(np.arctan2(pts[:, 1], pts[:, 0]))
    assert d.min() >= 1.2 and d.max() <= 1.8
    assert az.min() >= -30 and az.max() <= 30
    assert np.all(pts[:, 2] == 0.0)


def test_targets_drawn_in_an_envelope_lie_where_it_reached_them():
    from bottleflip_planner import envelope as E
    c = {(h, a): E.Cell(2.0, 3.0, 1.75, 3.25, [2.0, 3.0]) for h in (-0.3, 0.0) for a in (-30.0, 0.0, 30.0)}
    c[(0.0, 30.0)] = E.Cell(None, None, 0.0, 1e3, [])
    t = E.EnvelopeTable('k', 'iiwa7', [-0.3, 0.0], [-30.0, 0.0, 30.0], c)
    region = campaign.envelope_region(t)
    assert region == {'distance_m': (2.0, 3.0), 'azimuth_deg': (-30.0, 30.0), 'height_m': (-0.3, 0.0)}
    rng = np.random.default_rng(1)
    pts = np.array([campaign.sample_target_in_envelope(rng, t) for _ in range(300)])
    d = np.hypot(pts[:, 0], pts[:, 1])
    az = np.degrees(np.arctan2(pts[:, 1], pts[:, 0]))
    assert d.min() >= 2.0 and d.max() <= 3.0 and az.min() >= -30 and az.max() <= 30
    # nothing where the (0, +30) corner reached nothing: no target above -0.3 m at azimuth > 0
    assert not np.any((az > 0) & (pts[:, 2] > -0.3 + 1e-9))
    assert np.all(az <= 1e-9) and az.min() < -15 and pts[:, 2].min() < -0.15 < pts[:, 2].max()
    with pytest.raises(ValueError, match='no target'):
        campaign.sample_target_in_envelope(rng, t, {'distance_m': (3.5, 4.0), 'azimuth_deg': (0, 10),
                                                    'height_m': (0.0, 0.0)}, max_draws=50)
