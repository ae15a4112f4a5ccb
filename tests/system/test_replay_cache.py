"""The frontend replay cache: computed once, verified on every use, rebuilt when damaged."""

import numpy as np

from simulator.slam.frontend_config import FrontendConfig
from simulator.slam.packet import decode_keyframe
from simulator.system.replay_cache import frontend_replay, replay_key, single_threaded_opencv
from simulator.system.sequence_vo import frontend_for_sequence
from simulator.world.tum import TumSequence


def test_replay_is_reused_verified_and_rebuilt_when_corrupt(shared_data, tmp_path, monkeypatch):
    monkeypatch.setenv("SLAMSIM_CACHE", str(tmp_path))
    seq = shared_data / "tum/fr1_desk_9"
    config = FrontendConfig()
    first = frontend_replay(seq, config, agent_id=0)
    assert first.n_frames == 9 and first.n_keyframes >= 1
    kf = decode_keyframe(first.packet(0))
    assert kf.agent_id == 0 and kf.seq == 0 and kf.timestamp_s == first.timestamps_s[0]
    entry = tmp_path / "frontend" / replay_key(seq, config)
    packets = entry / "packets.bin"
    mtime = packets.stat().st_mtime_ns
    again = frontend_replay(seq, config, agent_id=0)
    assert packets.stat().st_mtime_ns == mtime  # reused, not rebuilt
    np.testing.assert_array_equal(again.poses, first.poses)
    data = bytearray(packets.read_bytes())
    data[100] ^= 0xFF
    packets.write_bytes(bytes(data))
    rebuilt = frontend_replay(seq, config, agent_id=0)
    assert rebuilt.packet(0) == first.packet(0)  # detected and rebuilt, identical
    np.testing.assert_array_equal(rebuilt.poses, first.poses)


def test_other_settings_or_sequences_get_their_own_entry(shared_data):
    seq = shared_data / "tum/fr1_desk_9"
    keys = {
        replay_key(seq, FrontendConfig()),
        replay_key(seq, FrontendConfig(n_features=500)),
        replay_key(shared_data / "tum/fr1_rpy_100", FrontendConfig()),
    }
    assert len(keys) == 3


def test_agents_on_one_sequence_share_its_entry_under_their_own_ids(shared_data, tmp_path, monkeypatch):
    """The frontend's output does not depend on the agent but for the id its keyframes carry."""
    monkeypatch.setenv("SLAMSIM_CACHE", str(tmp_path))
    seq = shared_data / "tum/fr1_desk_9"
    mine, theirs = frontend_replay(seq, FrontendConfig(), agent_id=0), frontend_replay(seq, FrontendConfig(), 3)
    assert mine.packets_path == theirs.packets_path
    a, b = decode_keyframe(mine.packet(1)), decode_keyframe(theirs.packet(1))
    assert (a.agent_id, b.agent_id) == (0, 3) and a.seq == b.seq == 1
    np.testing.assert_array_equal(a.descriptors, b.descriptors)
    np.testing.assert_array_equal(a.pose_world_cam, b.pose_world_cam)
    # and the frontend run as agent 3 gives exactly the entry's results (an independent check)
    sequence = TumSequence(seq)
    frontend = frontend_for_sequence(sequence, FrontendConfig(), 3)
    with single_threaded_opencv():
        results = [frontend.track(f.rgb, f.depth_m, f.timestamp_s) for f in (sequence[i] for i in range(len(sequence)))]
    np.testing.assert_array_equal([r.pose_world_cam for r in results], mine.poses)
    assert [r.keyframe.agent_id for r in results if r.keyframe] == [3] * mine.n_keyframes
