# One simulated pedestrian's true state (ground truth of mip simulate).
# World frame (the PersonArray header's frame_id); SI units.
int32 id                          # stable id: the pedestrian's index in the episode's spawn schedule
geometry_msgs/Point position      # m (z = 0)
geometry_msgs/Vector3 velocity    # m/s
float64 body_yaw                  # rad, body (torso) heading
float64 gaze_yaw                  # rad, head/gaze direction in the world frame
bool aware                        # true awareness of the robot (noticed it within the last awareness_memory s)
bool distracted                   # notices the robot late and at short range (docs/simulation.md)
string kind                       # "pedestrian" or "rider"
int32 group                       # group id, -1 when walking alone
string flow                       # name of the scenario flow it belongs to
bool minor_flow                   # whether that flow is a minor counterflow
float64 desired_speed             # m/s
float64 radius                    # m, body radius used for collisions
float64 gait_phase                # rad, phase of the walking cycle (legs) in [0, 2 pi)
