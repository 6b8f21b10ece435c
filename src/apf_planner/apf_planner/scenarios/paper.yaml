# Reconstruction of the paper's scenario (Table I, Fig. 3). The paper gives no
# coordinates: these are chosen so that the plain APF is trapped and the Verlet heuristic
# escapes. PLACEHOLDER: tuned by the planner issue.
name: paper
field:
  size: [14.0, 6.0]
start: [1.0, 1.0]
goal: [13.0, 5.0]
altitude: 1.0
obstacles:
  - name: left
    circle: {center: [4.0, 3.0], radius: 0.8}
    repulsive_gain: 0.6
  - name: center
    circle: {center: [7.0, 3.5], radius: 0.8}
    repulsive_gain: 2.4
  - name: right
    circle: {center: [10.0, 3.0], radius: 0.8}
    repulsive_gain: 5.0
planner:
  attractive_gain: 0.8
  influence_distance: 0.5
  point_spacing: 0.2
  method: verlet
