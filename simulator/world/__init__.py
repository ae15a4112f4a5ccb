"""pybullet scenes, robots, RGB-D camera and TUM-format recording/reading (no simulated time).

Public entry points (import them from their modules; this package imports nothing heavy):

- `config.WorldConfig` (scene, robots, camera, depth_noise, rgb_noise): the scenario's `world:` section.
- `recording.record_world(world, duration_s, seed, out_dir=None, progress=True, processes=None,
  scene_dir=None) -> list[RecordedSequence]`: every agent's sequence in the frame cache.
- `recording.camera_poses(robot, camera, n_frames)`: (base_T_cam, world_T_cam per frame), no rendering.
- `scene_spec.load_scene(name_or_path)`: a `scenarios/worlds/*.yaml` scene.
- `renderer.RgbdRenderer(scene, intrinsics, near_m, far_m).render(world_T_cam)`: one ideal RGB-D image.
- `cache.cache_key / write_manifest / verify_entry`: the content-addressed cache entry discipline.
- `tum.TumSequence`: the reader for rendered and real TUM RGB-D sequences.
"""
