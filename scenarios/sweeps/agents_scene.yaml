# Paper Table 5 (per-agent APE RMSE) and Fig. 4 / Fig. 7 (fused maps): basic and extended scenes with
# two and three agents. The first 60 s of each trajectory (the three-agent scenarios share agents 0 and
# 1 with the two-agent ones, so 4 x 600 frames per scene are rendered once); drop the `set` line for the
# scenarios' full 120 s / 240 s (about 15 more minutes of rendering on 2 cores).
name: agents_scene
experiment: agents_scene
set: {source: world, duration_s: 60}
axes:
  scenario: [../basic_2agents.yaml, ../basic_3agents.yaml, ../extended_2agents.yaml, ../extended_3agents.yaml]
