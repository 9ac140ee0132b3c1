"""The browser view on an in-process throw (no ROS): the sequencer, the
InProcessBackend and a World feed the same scene the viz node draws."""
import socket
import urllib.request

import numpy as np
import pytest

from bottleflip_core.scenario import load_scenario
from bottleflip_executive.inprocess_backend import InProcessBackend
from bottleflip_executive.throw_sequence import SequenceOptions, ThrowRequest, run_throw
from bottleflip_viz.inprocess_view import InProcessView


def _free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def test_inprocess_throw_feeds_the_view():
    sc = load_scenario()
    backend = InProcessBackend(sc)
    view = InProcessView(sc, port=_free_port())
    try:
        assert urllib.request.urlopen(view.url, timeout=10).status == 200
        view.attach(backend.world)
        rep = run_throw(view.observe(backend), ThrowRequest(), SequenceOptions.for_scenario(sc),
                        on_phase=view.set_phase)
        view.set_report(rep)
        # what the view needs is a throw that flew and landed; whether it stood up is physics (~90 %)
        assert rep.outcome is not None, rep.message
        shapes = {s.name: s for s in view.scene.shapes()}
        assert {'swing/tcp_path', 'release/point', 'arc/predicted', 'trace/actual', 'bottle/body'} <= set(shapes)
        # the view followed the world: the bottle is drawn where the world has it (last update <= 20 ms sim ago)
        p_world = backend.world.bottle_pose()[:3, 3]
        assert np.linalg.norm(shapes['bottle/body'].X_W[:3, 3] - shapes['bottle/body'].X_W[:3, 2] *
                              sc.bottle.body_length_m / 2 - p_world) < 0.01
        # 50 Hz of sim time over the swing and flight: the trace has many points, ending at the settled bottle
        assert len(shapes['trace/actual'].points) > 50
        assert np.linalg.norm(shapes['trace/actual'].points[-1] - p_world) < 0.02
        head = 'success' if rep.success else f'failed: {rep.outcome.failure_reason}'
        assert shapes['outcome/text'].text.startswith(head), (shapes['outcome/text'].text, rep.message)
        assert view.view.updates > 100
        assert view.view.node_names() == set(shapes)
    finally:
        view.view.close()


def test_campaign_throws_feed_the_view():
    """A serial campaign with a viewer port: each throw goes through the view."""
    from bottleflip_executive import campaign_engines as engines
    port = _free_port()
    setup = engines.make_setup(viewer_port=port)
    tasks = [engines.ThrowTask(i, 1000 + i, None) for i in range(2)]
    view = None
    try:
        recs = engines.run_serial(tasks, setup)
        view = engines.worker_view(setup, engines.worker_backend(setup))   # the one the throws used
        assert urllib.request.urlopen(view.url, timeout=10).status == 200
        names = {s.name for s in view.scene.shapes()}
        assert {'swing/tcp_path', 'arc/predicted', 'trace/actual'} <= names
        text = next(s.text for s in view.scene.shapes() if s.name == 'outcome/text')
        assert text == recs[-1]['message']
        assert len(recs) == 2 and all('phase' in r for r in recs)
    finally:
        if view is not None:
            view.view.close()
