# Reconstruction of the paper's scenario (Table I, Fig. 3). The paper prints no
# coordinates; only the field (14 x 6 m), three obstacles at least 0.6 m apart, the 0.5 m
# influence ("threshold distance to realize the impact"), the 0.2 m point spacing,
# RFC = [0.6, 2.4, 5] for the obstacles it calls left, center and right, and AFC = 0.8.
# The positions were chosen (a seeded search, then by hand) so that, as in Fig. 3:
#  - the plain APF is trapped early, at the entrance of the gap between left and center;
#  - the Verlet heuristic predicts that minimum near [2.9, 4.6] (the paper: [2.9, 5.0]),
#    neglects center (the paper neglects center too), and passes;
#  - a second local minimum is predicted next to the goal, in the influence of right
#    (the goal is 0.28 m from it), where neglecting right lets the path reach the goal.
# Path length 11.45 m (the paper: 11.50 m). See docs/planner.md.
name: paper
field:
  size: [14.0, 6.0]
start: [1.0, 5.0]
goal: [12.0, 2.5]
altitude: 1.0
obstacles:
  - name: left
    circle: {center: [3.04, 3.62], radius: 0.54}
    repulsive_gain: 0.6
  - name: center
    circle: {center: [3.72, 5.2], radius: 0.52}
    repulsive_gain: 2.4
  - name: right
    circle: {center: [12.3, 1.7], radius: 0.6}
    repulsive_gain: 5.0
planner:
  attractive_gain: 0.8
  repulsive_gain: 1.0
  influence_distance: 0.5
  point_spacing: 0.2
  method: verlet
