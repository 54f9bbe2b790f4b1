# The scores of one episode (topic /mip/metrics, written by `mip score`; docs/metrics.md).
# One message per episode. Every float64 is NaN when the log lacks what the metric needs; the
# reason is in `missing`. Units are in the field names (pct = percent, s, m, m_per_s3, ...).
std_msgs/Header header            # stamp = end of the scored episode
string episode                    # log name
string scenario
string policy
int64 seed                        # -1 when unknown
string outcome                    # "goal", "collision", "timeout", "left_area" or "" (unknown)
string outcome_source             # "log" (/sim/outcome) or "derived" (from the data)
# The paper's nine (success, timeout and collision are 0/1 per episode; rates are their means)
float64 complete_ratio_pct
float64 success
float64 timeout
float64 collision
float64 collisions_at_fault       # 0/1: the robot moved into the person (or a wall)
float64 collisions_not_at_fault   # 0/1: a person walked into the standing or retreating robot
float64 left_area                 # 0/1: the robot left the scenario's bounds (a failure)
float64 freezing_count
float64 jerk_m_per_s3
float64 frontal_interactions
float64 cumulative_density_s_per_m2
float64 execution_time_s
# Beside them
float64 time_to_goal_s
float64 pedestrians_met
float64 minor_flow_pedestrians_met
float64 min_distance_m
float64 min_body_gap_m
float64 path_length_m
float64 path_irregularity_rad_per_m
# Disturbance the planner predicted for its chosen trajectory (mean / max over cycles)
float64 idp_predicted_mean
float64 idp_predicted_max
float64 fdp_predicted_mean
float64 fdp_predicted_max
# Disturbance of the driven trajectory, scored with the planner's models
float64 idp_realised_mean
float64 idp_realised_max
float64 fdp_realised_mean
float64 fdp_realised_max
# Ground truth from the robot-absent counterfactual
float64 deviation_mean_m
float64 deviation_max_m
float64 extra_distance_total_m
float64 time_lost_total_s
float64 disturbed_pedestrians
bool partial                      # a data problem (gap, single message, ...) may have changed a value
string missing                    # "columns: reason; ..." for every NaN
string warnings                   # data problems found, "; "-separated
