// `mrio sim --scenario NAME --imu PROFILE [--radars N|list] [--radar-model FILE] [--seed S] [--duration-scale
// X]
//           [--baro] --out FILE.bag`
#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <memory>
#include <string>

#include "commands.h"
#include "mrio/sim/sim_io.h"
#include "mrio/sim/simulator.h"

namespace mrio {

void registerSimCommand(CLI::App& app) {
  struct Args {
    std::string scenario = "tunnel_loop", imu = "pixhawk", radars = "all", rig = "rig_six_radar.yaml",
                radar_model, out;
    std::uint64_t seed = 1;
    double duration_scale = 1.0;
    bool noise_free = false, no_people = false, no_ghosts = false, baro = false, quiet = false;
    double baro_noise = sim::SimBaroOptions{}.noise_m;
    int threads = 0;
  };
  auto args = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand(
      "sim",
      "Simulate a multi-radar + IMU ground robot in a tunnel; writes a ROS 1 bag, FILE.gt.tum and FILE.json");
  cmd->add_option("--scenario,-s", args->scenario,
                  "tunnel_loop (~105 m loop), slope (steep, out and back), long")
      ->check(CLI::IsMember(sim::scenarioNames()))
      ->capture_default_str();
  cmd->add_option("--imu", args->imu, "IMU profile: pixhawk, vn100 or a profile YAML")->capture_default_str();
  cmd->add_option(
         "--radars,-r", args->radars,
         "radars of the rig: all, N (the first N) or a list of names / 1-based indices (front,rear or 1,5)")
      ->capture_default_str();
  cmd->add_option("--rig", args->rig, "rig file (run-config YAML with radars and imu extrinsics)")
      ->capture_default_str();
  cmd->add_option("--radar-model", args->radar_model,
                  "radar model YAML overriding the TI IWR6843AOP defaults (any of: rate_hz, fov_*_deg, "
                  "*_resolution, *_sigma*, dropout, max_points_*, multipath_rate, mirror_rate, ...)");
  cmd->add_option("--seed", args->seed, "random seed (geometry, motion, noise)")->capture_default_str();
  cmd->add_option("--duration-scale", args->duration_scale,
                  "scales the distance driven (loop laps, slope round trips, long length)")
      ->check(CLI::Range(0.05, 20.0))
      ->capture_default_str();
  cmd->add_option("--out,-o", args->out, "output bag (FILE.gt.tum and FILE.json are written beside it)")
      ->required();
  cmd->add_flag("--noise-free", args->noise_free,
                "exact sensors: no noise, bias, quantisation or AHRS error");
  cmd->add_flag("--no-people", args->no_people, "no pedestrians");
  cmd->add_flag("--no-ghosts", args->no_ghosts, "no multipath or mirror ghosts");
  cmd->add_flag("--baro", args->baro,
                "also write a barometer (sensor_msgs/FluidPressure on /baro, 50 Hz; run with "
                "input.pressure_topic: /baro to fuse it)");
  cmd->add_option("--baro-noise", args->baro_noise, "[m] the barometer's white height noise per reading")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--threads", args->threads, "radar threads (0: all cores)")->capture_default_str();
  cmd->add_flag("--quiet,-q", args->quiet, "print nothing on success");
  cmd->callback([args]() {
    const auto wall0 = std::chrono::steady_clock::now();
    sim::SimOptions o;
    o.scenario = args->scenario;
    o.seed = args->seed;
    o.duration_scale = args->duration_scale;
    o.noise_free = args->noise_free;
    o.people = !args->no_people;
    o.ghosts = !args->no_ghosts;
    o.threads = args->threads;
    o.baro.enabled = args->baro;
    o.baro.noise_m = args->baro_noise;
    if (!args->radar_model.empty()) o.radar = sim::loadRadarModel(args->radar_model);
    std::string imu_path;
    o.imu = sim::loadNamedImuProfile(args->imu, &imu_path);
    const std::string rig_path = sim::findConfigFile(args->rig);
    o.rig = sim::selectRadars(sim::loadSimRig(rig_path), args->radars);
    const sim::SimResult r = sim::simulate(o);
    const sim::SimOutputPaths paths = sim::writeOutputs(r, args->out);
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    if (args->quiet) return;
    fmt::print("mrio sim: {} (seed {}): {}\n", r.scenario.name, o.seed, r.scenario.description);
    fmt::print("  {:.1f} s, {:.1f} m driven, moving from t = {:.2f} s; imu {} ({}), rig {}\n", r.duration,
               r.scenario.path_length, r.scenario.motion_start, o.imu.name, imu_path, rig_path);
    fmt::print("  {} IMU samples, {} ground-truth poses, {} radar frames from {} radars\n", r.imu.size(),
               r.ground_truth.size(), r.scans.size(), o.rig.radars.size());
    for (std::size_t i = 0; i < o.rig.radars.size(); ++i) {
      const sim::PointStats s = sim::pointStats(r, static_cast<int>(i), r.scenario.motion_start);
      fmt::print(
          "  {:<10} {:<24} points/frame while moving: mean {:4.1f}  p10 {:2.0f}  p50 {:2.0f}  p90 {:2.0f}  "
          "max {:2.0f}"
          "  (person {}, multipath {}, mirror {})\n",
          o.rig.radars[i].name, o.rig.radars[i].topic, s.mean, s.p10, s.p50, s.p90, s.max, s.by_kind[1],
          s.by_kind[2], s.by_kind[3]);
    }
    const sim::PointStats still = sim::pointStats(r, -1, 0.0, r.scenario.motion_start - 0.2);
    if (!r.pressure.empty())
      fmt::print("  barometer: {} readings on {} ({:g} m noise)\n", r.pressure.size(), o.baro.topic,
                 o.baro.noise_m);
    fmt::print("  standing still at the start: {:.2f} points/frame\n", still.mean);
    fmt::print("  wrote {}, {}, {} in {:.2f} s (simulation {:.2f} s)\n", paths.bag, paths.tum, paths.json,
               wall, r.generation_s);
  });
}

}  // namespace mrio
