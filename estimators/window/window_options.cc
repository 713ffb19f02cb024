#include "mrio/estimators/window/window_options.h"

#include <cmath>

namespace mrio {

void visitOptions(OptionsVisitor& v, WindowOptions& o) {
  v.section("front_end", [&](OptionsVisitor& s) { visitOptions(s, o.front_end); });
  v.field("window_s", o.window_s);
  v.field("accel_bias_walk", o.accel_bias_walk);
  v.field("gyro_bias_walk", o.gyro_bias_walk);
  v.field("accel_bias_rate_walk", o.accel_bias_rate_walk);
  v.field("accel_bias_rate_init_sigma", o.accel_bias_rate_init_sigma);
  v.choice("gauge", o.gauge, {"first_slot", "oldest_slot"});
  v.field("reanchor_position_sigma", o.reanchor_position_sigma);
  v.field("solve_every_slots", o.solve_every_slots);
  v.field("doppler_sigma", o.doppler_sigma);
  v.choice("robust_loss", o.robust_loss, {"none", "huber", "cauchy"});
  v.field("robust_scale", o.robust_scale);
  v.field("doppler_gate", o.doppler_gate);
  v.choice("doppler_factor", o.doppler_factor, {"compressed", "per_point"});
  v.field("errors_in_variables", o.errors_in_variables);
  v.field("radar_rotation_sigma", o.radar_rotation_sigma);
  v.field("ahrs_tilt_sigma", o.ahrs_tilt_sigma);
  v.field("zero_velocity_sigma", o.zero_velocity_sigma);
  v.field("zero_rate_sigma", o.zero_rate_sigma);
  v.choice("linear_solver", o.linear_solver, {"auto", "dense_normal_cholesky", "sparse_normal_cholesky"});
  v.field("sparse_above_slots", o.sparse_above_slots);
  v.choice("sparse_library", o.sparse_library, {"auto", "suite_sparse", "eigen_sparse"});
  v.field("initial_trust_region_radius", o.initial_trust_region_radius);
  v.field("max_iterations", o.max_iterations);
  v.field("max_solve_time_s", o.max_solve_time_s);
  v.field("output_blend_s", o.output_blend_s);
  v.field("output_lag_s", o.output_lag_s);
  v.field("reintegrate_accel_bias", o.reintegrate_accel_bias);
  v.field("reintegrate_gyro_bias", o.reintegrate_gyro_bias);
  v.field("marginalization_eps", o.marginalization_eps);
  v.field("batch_max_iterations", o.batch_max_iterations);
  v.field("batch_max_solve_time_s", o.batch_max_solve_time_s);
}

std::string WindowOptions::validate() const {
  const std::string fe = front_end.validate();
  if (!fe.empty()) return "front_end: " + fe;
  if (!(window_s > 0.0 && window_s <= 60.0)) return "window_s must be in (0, 60] s";
  if (gauge != "first_slot" && gauge != "oldest_slot") return "gauge must be first_slot or oldest_slot";
  if (!std::isfinite(reanchor_position_sigma))
    return "reanchor_position_sigma must be finite (<= 0: only when the prior's spread exceeds its floor)";
  if (solve_every_slots < 1) return "solve_every_slots must be >= 1";
  if (!(accel_bias_rate_walk >= 0.0)) return "accel_bias_rate_walk must be >= 0 (0: no rate state)";
  if (!(accel_bias_rate_init_sigma > 0.0)) return "accel_bias_rate_init_sigma must be > 0";
  if (!(doppler_sigma > 0.0)) return "doppler_sigma must be > 0";
  if (robust_loss != "none" && robust_loss != "huber" && robust_loss != "cauchy")
    return "robust_loss must be none, huber or cauchy";
  if (!(robust_scale > 0.0)) return "robust_scale must be > 0";
  if (!(doppler_gate > 0.0)) return "doppler_gate must be > 0";
  if (doppler_factor != "compressed" && doppler_factor != "per_point")
    return "doppler_factor must be compressed or per_point";
  if (!(radar_rotation_sigma.minCoeff() >= 0.0 && radar_rotation_sigma.maxCoeff() < 0.5))
    return "radar_rotation_sigma must be in [0, 0.5) rad per axis (0: that axis as configured)";
  if (!(zero_velocity_sigma > 0.0) || !(zero_rate_sigma > 0.0))
    return "zero_velocity_sigma and zero_rate_sigma must be > 0";
  if (linear_solver != "auto" && linear_solver != "dense_normal_cholesky" &&
      linear_solver != "sparse_normal_cholesky")
    return "linear_solver must be auto, dense_normal_cholesky or sparse_normal_cholesky";
  if (sparse_above_slots < 1) return "sparse_above_slots must be >= 1";
  if (sparse_library != "auto" && sparse_library != "suite_sparse" && sparse_library != "eigen_sparse")
    return "sparse_library must be auto, suite_sparse or eigen_sparse";
  if (!(initial_trust_region_radius > 0.0)) return "initial_trust_region_radius must be > 0";
  if (max_iterations < 1) return "max_iterations must be >= 1";
  if (!(output_blend_s >= 0.0)) return "output_blend_s must be >= 0 (0: no blending)";
  if (!(output_lag_s >= 0.0)) return "output_lag_s must be >= 0 (0: out as a slot leaves the window)";
  if (!(max_solve_time_s > 0.0)) return "max_solve_time_s must be > 0";
  if (!(reintegrate_accel_bias > 0.0) || !(reintegrate_gyro_bias > 0.0))
    return "reintegrate thresholds must be > 0";
  if (batch_max_iterations < 1 || !(batch_max_solve_time_s > 0.0))
    return "batch_max_iterations must be >= 1 and batch_max_solve_time_s > 0";
  if (!(marginalization_eps > 0.0 && marginalization_eps < 1e-3))
    return "marginalization_eps must be in (0, 1e-3)";
  const Stage1Options& s = front_end.stage1;
  if (!(s.init_tilt_sigma > 0.0 && s.init_velocity_sigma > 0.0 && s.init_accel_bias_sigma > 0.0 &&
        s.init_gyro_bias_sigma > 0.0))
    return "front_end.stage1 init sigmas must be > 0 (the window's start prior)";
  return "";
}

}  // namespace mrio
