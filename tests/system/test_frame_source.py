"""The frontend over the frames an edge takes: replayed where a cached run took the same frames,
computed live (and then cached) where none did. On 30 frames of fr1_rpy, in a private cache."""

import numpy as np
import pytest

from simulator.slam.frontend import Frontend
from simulator.slam.frontend_config import FrontendConfig
from simulator.system.frame_source import FrameSource
from simulator.system.replay_cache import frontend_replay, single_threaded_opencv, subset_entries
from simulator.system.sequence_vo import frontend_for_sequence
from simulator.world.tum import TumSequence

N = 30
SUBSET = [i for i in range(N) if i not in (10, 11, 17)]  # an edge that skipped three frames


@pytest.fixture(scope="module")
def replay(shared_data, tmp_path_factory):
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("SLAMSIM_CACHE", str(tmp_path_factory.mktemp("cache")))
        yield frontend_replay(shared_data / "tum/fr1_rpy_100", FrontendConfig(), 0, max_frames=N)


def _no_frontend(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("the frontend ran although a cached replay holds these frames")

    monkeypatch.setattr(Frontend, "track", refuse)


def test_a_run_that_skips_nothing_is_served_by_the_replay_without_the_frontend(replay, monkeypatch):
    _no_frontend(monkeypatch)
    source = FrameSource(replay, FrontendConfig())
    frames = [source.track(i) for i in range(N)]
    assert source.frames_computed == 0 and source.finish() is None
    assert np.array_equal(np.array([f.pose for f in frames]), replay.poses)


def test_a_run_that_skips_frames_gets_the_real_frontend_on_those_frames_and_caches_them(replay, monkeypatch):
    source = FrameSource(replay, FrontendConfig())
    frames = [source.track(i) for i in SUBSET]
    assert source.frames_computed == len(SUBSET) - 10  # frames 0-9 came from the replay
    entry = source.finish()
    assert entry is not None and subset_entries(source.base_key) == [entry]

    # Independent reference: the frontend run on exactly these frames from scratch.
    seq = TumSequence(replay.sequence_dir)
    frontend = frontend_for_sequence(seq, FrontendConfig(), 0)
    with single_threaded_opencv():
        direct = [frontend.track(seq[i].rgb, seq[i].depth_m, seq[i].timestamp_s) for i in SUBSET]
    assert [f.index for f in frames] == SUBSET
    np.testing.assert_allclose([f.pose for f in frames], [r.pose_world_cam for r in direct], atol=1e-12)
    assert [f.keyframe_seq for f in frames] == [r.keyframe.seq if r.keyframe else -1 for r in direct]

    # The same frames again: the subset entry serves them, the frontend does not run.
    _no_frontend(monkeypatch)
    again = FrameSource(replay, FrontendConfig())
    replayed = [again.track(i) for i in SUBSET]
    assert again.frames_computed == 0 and again.finish() is None
    assert [f.packet for f in replayed] == [f.packet for f in frames]
    np.testing.assert_array_equal([f.pose for f in replayed], [f.pose for f in frames])


def test_frames_must_come_in_order(replay):
    source = FrameSource(replay, FrontendConfig())
    source.track(3)
    with pytest.raises(ValueError, match="frames must be taken in order: 2 after 3"):
        source.track(2)
