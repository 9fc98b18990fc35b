/* Written by derive/codegen.py (make derive): the generated functions, in 4 C files that
   compile in parallel, and their batch forms. Do not edit. */
#ifndef SPACEMANIP_MODEL_H
#define SPACEMANIP_MODEL_H
#include "spacemanip_model_0.h"
#include "spacemanip_model_1.h"
#include "spacemanip_model_2.h"
#include "spacemanip_model_3.h"

int closed_loop_derivative_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int closed_loop_substep_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int contact_update_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int closed_loop_period_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int closed_loop_derivative_aligned_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int closed_loop_substep_aligned_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int contact_update_aligned_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int closed_loop_period_aligned_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int closed_loop_derivative_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int closed_loop_substep_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int contact_update_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int closed_loop_period_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int closed_loop_derivative_aligned_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int closed_loop_substep_aligned_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int contact_update_aligned_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int closed_loop_period_aligned_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int mass_matrix_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int bias_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int forward_dynamics_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int generalized_forward_dynamics_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int qdot_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int ee_pose_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int force_loop_reduction_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int paper_control_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int rigid_kinematics_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int rigid_rim_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int rigid_derivative_aligned_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int rigid_step_aligned_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int rigid_rim_aligned_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int kinetic_energy_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int ee_pose_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int ee_jacobian_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int ee_bias_acceleration_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int rigid_derivative_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int rigid_step_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int rigid_impact_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int rigid_rim_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int rigid_no_stops_derivative_aligned_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int rigid_no_stops_step_aligned_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int rigid_kinematics_aligned_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int generalized_force_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int total_energy_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int end_stops_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int ee_jacobian_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int base_rotation_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int attitude_error_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int table_substep_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int rigid_derivative_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int rigid_no_stops_derivative_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int rigid_step_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int rigid_no_stops_step_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int paper_control_aligned_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int table_substep_aligned_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int rigid_impact_aligned_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int mass_matrix_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int bias_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int system_momentum_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int total_energy_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int force_loop_reduction_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int attitude_loop_reduction_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int table_substep_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int rigid_kinematics_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int rigid_impact_aligned_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int rigid_rim_aligned_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int generalized_momentum_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int constrained_dynamics_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int system_momentum_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int kinetic_energy_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int ee_bias_acceleration_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int attitude_loop_reduction_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int rigid_impact_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int rigid_no_stops_derivative_aligned_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int rigid_no_stops_step_aligned_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int rigid_kinematics_aligned_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int generalized_momentum_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int generalized_force_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int forward_dynamics_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int generalized_forward_dynamics_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int constrained_dynamics_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int qdot_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int end_stops_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int base_rotation_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int paper_control_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int rigid_no_stops_derivative_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int rigid_no_stops_step_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int paper_control_aligned_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int table_substep_aligned_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int rigid_derivative_aligned_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
int rigid_step_aligned_axes2_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);
#endif /* SPACEMANIP_MODEL_H */
