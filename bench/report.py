#!/usr/bin/env python3
"""Build a report (PNG plots + report.md) from a campaign's records.

    python bench/report.py results/campaign-XYZ        # reads records.jsonl there

Plots: success over target distance and azimuth (a map), landing scatter on
the platform, flip-angle and tilt histograms, planned vs actual release, phase
timings, failure reasons. Where bench/results/release.json exists (the
release benchmark: this planner vs the paper's formulations, bottle spawned at
the release state), its numbers are tabled beside the campaign's.
"""
from __future__ import annotations

import json
import math
import os
import sys

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
import _paths  # noqa: E402,F401  (workspace packages on sys.path)

from bottleflip_executive import campaign  # noqa: E402


def _get(r, *keys):
    for k in keys:
        if not isinstance(r, dict):
            return None
        r = r.get(k)
    return r


def _arr(records, *keys, only=None):
    out = []
    for r in records:
        if only is not None and bool(r.get('success')) != only:
            continue
        v = _get(r, *keys)
        if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
            out.append(v)
    return np.asarray(out, float)


def plot_map(records, path):
    fig, ax = plt.subplots(figsize=(6, 5))
    for ok, c, lab in ((True, 'tab:green', 'success'), (False, 'tab:red', 'failure')):
        rs = [r for r in records if bool(r.get('success')) == ok]
        if rs:
            ax.scatter([r['target_azimuth_deg'] for r in rs], [r['target_distance_m'] for r in rs], c=c,
                       label=f'{lab} ({len(rs)})', s=22, alpha=0.8)
    # binned success rate as text
    d = np.array([r['target_distance_m'] for r in records])
    a = np.array([r['target_azimuth_deg'] for r in records])
    s = np.array([bool(r.get('success')) for r in records])
    if len(records) >= 8:
        de = np.linspace(d.min(), d.max() + 1e-9, 4)
        ae = np.linspace(a.min(), a.max() + 1e-9, 4)
        for i in range(3):
            for j in range(3):
                m = (d >= de[i]) & (d < de[i + 1]) & (a >= ae[j]) & (a < ae[j + 1])
                if m.sum():
                    ax.text((ae[j] + ae[j + 1]) / 2, (de[i] + de[i + 1]) / 2, f'{100 * s[m].mean():.0f}%\n(n={m.sum()})',
                            ha='center', va='center', fontsize=8, color='k',
                            bbox=dict(facecolor='white', alpha=0.6, lw=0))
    ax.set_xlabel('target azimuth (deg)')
    ax.set_ylabel('target distance from the base (m)')
    ax.set_title('success over target distance and azimuth')
    ax.legend(loc='upper right', fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_landing(records, path):
    fig, ax = plt.subplots(figsize=(5, 5))
    ax.add_patch(plt.Rectangle((-0.1, -0.1), 0.2, 0.2, fill=False, lw=2, color='k', label='target top'))
    for ok, c in ((True, 'tab:green'), (False, 'tab:red')):
        pts = []
        for r in records:
            fp, tg = _get(r, 'outcome', 'final_p_WB'), r.get('target')
            if fp and tg and bool(r.get('success')) == ok:
                # In the target's frame, x along the throw direction.
                az = math.atan2(tg[1], tg[0])
                dx, dy = fp[0] - tg[0], fp[1] - tg[1]
                pts.append((math.cos(az) * dx + math.sin(az) * dy, -math.sin(az) * dx + math.cos(az) * dy))
        if pts:
            pts = np.asarray(pts)
            ax.scatter(pts[:, 0], pts[:, 1], c=c, s=14, alpha=0.8, label='success' if ok else 'failure')
    ax.set_xlim(-0.3, 0.3)
    ax.set_ylim(-0.3, 0.3)
    ax.set_aspect('equal')
    ax.set_xlabel('along the throw (m)')
    ax.set_ylabel('across (m)')
    ax.set_title('where the bottle came to rest')
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_histograms(records, path):
    fig, axs = plt.subplots(1, 2, figsize=(9, 3.6))
    flip = np.degrees(_arr(records, 'outcome', 'flip_angle'))
    tilt = np.degrees(_arr(records, 'outcome', 'tilt'))
    if flip.size:
        axs[0].hist(flip, bins=30, color='tab:blue')
    axs[0].axvspan(300, 420, color='tab:green', alpha=0.15, label='360 +- 60 deg')
    axs[0].set_xlabel('flip angle, release to first impact (deg)')
    axs[0].legend(fontsize=8)
    if tilt.size:
        axs[1].hist(np.clip(tilt, 0, 95), bins=30, color='tab:orange')
    axs[1].axvline(10, color='tab:green', ls='--', label='upright bound 10 deg')
    axs[1].set_xlabel('settled tilt (deg)')
    axs[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_release(records, path):
    fig, axs = plt.subplots(1, 3, figsize=(12, 3.8))
    labels = [('v_WBcm', 'COM velocity (m/s)'), ('w_WB', 'angular velocity (rad/s)'), ('p_WBcm', 'COM position (m)')]
    for ax, (key, lab) in zip(axs, labels):
        for comp, c in zip(range(3), ('tab:red', 'tab:green', 'tab:blue')):
            pl = [_get(r, 'release_planned', key) for r in records]
            ac = [_get(r, 'release_actual', key) for r in records]
            xy = [(a[comp], b[comp]) for a, b in zip(pl, ac) if a and b]
            if xy:
                xy = np.asarray(xy)
                ax.scatter(xy[:, 0], xy[:, 1], s=10, c=c, label='xyz'[comp])
        lim = ax.get_xlim()
        ax.plot(lim, lim, 'k--', lw=0.8)
        ax.set_xlabel(f'planned {lab}')
        ax.set_ylabel('actual')
        ax.legend(fontsize=7)
    fig.suptitle('planned vs actual release state')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_timings(records, path):
    phases = []
    for r in records:
        for k in (r.get('phase_durations_s') or {}):
            if k not in phases:
                phases.append(k)
    fig, ax = plt.subplots(figsize=(7, 3.6))
    med = [np.median([(r.get('phase_durations_s') or {}).get(p, np.nan) for r in records
                      if p in (r.get('phase_durations_s') or {})]) for p in phases]
    ax.bar(phases, med, color='tab:purple')
    ax.set_ylabel('median wall time (s)')
    ax.set_title('phase timings')
    plt.setp(ax.get_xticklabels(), rotation=30, ha='right')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_failures(summary, path):
    reasons = summary.get('failure_reasons') or {}
    fig, ax = plt.subplots(figsize=(6, 3.2))
    if reasons:
        ks = sorted(reasons, key=reasons.get, reverse=True)
        ax.barh(ks, [reasons[k] for k in ks], color='tab:red')
    else:
        ax.text(0.5, 0.5, 'no failures', ha='center', va='center', transform=ax.transAxes)
    ax.set_xlabel('throws')
    ax.set_title('failure reasons')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _fmt(st, scale=1.0, unit='', digits=3):
    if not st:
        return '-'
    return f'{st["median"] * scale:.{digits}g} / {st["p95"] * scale:.{digits}g} {unit}'


def _band(x, edges):
    for a, b in zip(edges, edges[1:]):
        if a <= x < b or (x == b == edges[-1]):
            return (a, b)
    return None


def success_table(records, d_edges=(1.0, 1.75, 2.25, 2.75, 3.25, 4.0),
                  az_edges=(-90, -60, -30, 0, 30, 60, 90), z_edges=(-0.3, -0.1, 0.1, 0.3)) -> list:
    """Markdown lines: successes / throws per platform height band and azimuth band, and
    per height band and distance band (the success map over distance, azimuth and height);
    empty when every target sits in one height band."""
    def z_of(r):
        return float(r['target'][2])
    zs = [_band(z_of(r), z_edges) for r in records]
    if len({z for z in zs if z is not None}) < 2:
        return []
    out = ['## Success by platform height, azimuth and distance', '']
    for name, key, edges, unit in (('azimuth', 'target_azimuth_deg', az_edges, 'deg'),
                                   ('distance', 'target_distance_m', d_edges, 'm')):
        cols = list(zip(edges, edges[1:]))
        out += [f'| height \\ {name} ({unit}) | ' + ' | '.join(f'{a:g}..{b:g}' for a, b in cols) + ' | all |',
                '|---' * (len(cols) + 2) + '|']
        for zb in zip(z_edges, z_edges[1:]):
            rs = [r for r, z in zip(records, zs) if z == zb]
            cells = []
            for c in cols:
                rc = [r for r in rs if _band(float(r[key]), edges) == c]
                cells.append(f'{sum(bool(r["success"]) for r in rc)}/{len(rc)}' if rc else '-')
            out.append(f'| {zb[0]:+.1f}..{zb[1]:+.1f} m | ' + ' | '.join(cells)
                       + f' | {sum(bool(r["success"]) for r in rs)}/{len(rs)} |')
        out.append('')
    return out


def build_report(run_dir: str, records_name: str = 'records.jsonl') -> str:
    """Write the plots and report.md into run_dir; returns the report's path."""
    records = campaign.read_records(os.path.join(run_dir, records_name))
    summary = campaign.summarize(records)
    meta = {}
    mp = os.path.join(run_dir, 'summary.json')
    if os.path.isfile(mp):
        with open(mp) as f:
            meta = json.load(f)
    plots = {'map': 'success_map.png', 'landing': 'landing_scatter.png', 'hist': 'flip_tilt_hist.png',
             'release': 'release_planned_vs_actual.png', 'timings': 'phase_timings.png',
             'failures': 'failure_reasons.png'}
    plot_map(records, os.path.join(run_dir, plots['map']))
    plot_landing(records, os.path.join(run_dir, plots['landing']))
    plot_histograms(records, os.path.join(run_dir, plots['hist']))
    plot_release(records, os.path.join(run_dir, plots['release']))
    plot_timings(records, os.path.join(run_dir, plots['timings']))
    plot_failures(summary, os.path.join(run_dir, plots['failures']))
    deg = 180 / math.pi
    lines = ['# bottleflip campaign report', '',
             f'Command: `{meta.get("command", "python bench/evaluate.py ...")}`  ',
             f'Mode: {meta.get("mode", "?")}, throws: {summary["throws"]}, region: {meta.get("region", "?")}', '',
             '| metric | value (median / p95) |', '|---|---|',
             f'| success rate | {(summary["success_rate"] or 0) * 100:.1f} % ({summary["successes"]}/{summary["throws"]}) |',
             f'| landing error | {_fmt(summary["landing_error_m"], 1e3, "mm")} |',
             f'| landing error (successful throws) | {_fmt(summary["landing_error_success_m"], 1e3, "mm")} |',
             f'| settled tilt | {_fmt(summary["tilt_rad"], deg, "deg")} |',
             f'| flip angle | {_fmt(summary["flip_angle_rad"], deg, "deg")} |',
             f'| cap position error (perception) | {_fmt(summary["cap_error_m"], 1e3, "mm")} |',
             f'| grasp slip at release | {_fmt(summary["slip_translation_m"], 1e3, "mm")}, '
             f'{_fmt(summary["slip_rotation_rad"], deg, "deg")} |',
             f'| release COM position error | {_fmt(summary["release_position_error_m"], 1e3, "mm")} |',
             f'| release COM velocity error | {_fmt(summary["release_velocity_error_m_s"], 1, "m/s")} |',
             f'| release angular velocity error | {_fmt(summary["release_omega_error_rad_s"], 1, "rad/s")} |',
             f'| plan time (release + swing) | {_fmt(summary["plan_time_s"], 1, "s")} |',
             f'| wall time per throw | {_fmt(summary["wall_time_s"], 1, "s")} |',
             f'| sim time per throw | {_fmt(summary["sim_time_s"], 1, "s")} |', '',
             f'Failure reasons: `{json.dumps(summary["failure_reasons"])}`', '']
    lines += success_table(records)
    rel = os.path.join(ROOT, 'bench', 'results', 'release.json')
    if os.path.isfile(rel):
        with open(rel) as f:
            rj = json.load(f)
        lines += ['## This planner vs the paper (bottle spawned at the planned release, no arm)', '',
                  'From `bench/results/release.json` (`python bench/bench_release.py`):', '',
                  '```', json.dumps(rj.get('summary', rj), indent=1)[:3000], '```', '']
    lines += ['## Plots', '']
    for k, title in (('map', 'Success over target distance and azimuth'), ('landing', 'Landing scatter'),
                     ('hist', 'Flip angle and tilt'), ('release', 'Planned vs actual release'),
                     ('timings', 'Phase timings'), ('failures', 'Failure reasons')):
        lines += [f'### {title}', '', f'![{title}]({plots[k]})', '']
    vids = sorted(r['video'] for r in records if r.get('video'))
    if vids:
        lines += ['## Videos', ''] + [f'- [{os.path.basename(v)}]({os.path.relpath(v, run_dir)})' for v in vids]
    path = os.path.join(run_dir, 'report.md')
    with open(path, 'w') as f:
        f.write('\n'.join(lines) + '\n')
    with open(os.path.join(run_dir, 'summary_from_report.json'), 'w') as f:
        json.dump(summary, f, indent=2)
    return path


if __name__ == '__main__':
    if len(sys.argv) != 2:
        print(__doc__)
        sys.exit(2)
    print(build_report(sys.argv[1]))
