# Table 4 (issue 19): the stereo frontend through the whole system on the real EuRoC V1_01 clip (95
# pairs; tau_track 0.6 there, since the drone stands still and the default makes one keyframe) and a
# rendered stereo robot beside an RGB-D one on the same route of the basic scene. The paper's MH_01-03
# are not available here.
name: stereo
experiment: stereo
axes:
  scenario:
    name: scenario_file
    values: [../euroc/v101_stereo_cloud.yaml, ../basic_stereo.yaml]
    labels: [euroc_v101_clip, basic_stereo]
