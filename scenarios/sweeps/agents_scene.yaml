# Paper Table 5 (per-agent APE RMSE) and Fig. 4 / Fig. 7 (fused maps): basic and extended scenes with
# two and three agents, each at its scenario's own duration.
name: agents_scene
experiment: agents_scene
axes:
  scenario: [../basic_2agents.yaml, ../basic_3agents.yaml, ../extended_2agents.yaml, ../extended_3agents.yaml]
