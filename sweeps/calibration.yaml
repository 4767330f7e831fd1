# calibration: the paper rig (rigs/paper.yaml) against what the paper reports (issue 13): both
# subjects unfiltered, 9-degree steps, at the paper's 2048 x 1536. Compare first3 percent
# matched and percent inliers, mean extracted features and mean |%E| with the paper (Table I:
# the unfiltered dragonfly at 1.85 %). Results and the table: docs/results/calibration-2048.
# The cuboid is printed (plain, with layer lines) and so also measured on the dense cloud.
name: calibration
rig: paper
scene: [scenes/cuboid-paper.yaml, scenes/dragonfly-paper.yaml]
capture: {angle_step: 9}
reconstruction: {matcher: sequential, overlap: 3}
dense: true
seeds: [0, 1, 2]
