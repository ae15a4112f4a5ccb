# Paper Table 5 (APE RMSE per agent and collaborative) and Fig. 4 / Fig. 7 (fused maps): basic and
# extended scenes with two and three agents, each scenario's full duration (basic 150 s: a lap of the
# ring each; extended 210 s: a pass around each block). The three-agent scenarios share agents 0 and 1
# with the two-agent ones, so each scene renders 3 sequences (3 x 1,500 and 3 x 2,100 frames).
name: agents_scene
experiment: agents_scene
set: {source: world}
axes:
  scenario: [../basic_2agents.yaml, ../basic_3agents.yaml, ../extended_2agents.yaml, ../extended_3agents.yaml]
