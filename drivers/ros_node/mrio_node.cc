// `rosrun`-style live node: `mrio_node _config:=rig.yaml [_estimator:=mrio-window] [_output_dir:=out]`.
// Subscribes to the config's topics (or discovers them on the master), publishes
// mrio/odometry (real time), mrio/odometry_smoothed (smoothers) and odom -> body on /tf.
#include <ros/ros.h>

#include <csignal>
#include <exception>

#include "live_node.h"

namespace {
volatile std::sig_atomic_t g_stop = 0;
void onSignal(int) { g_stop = 1; }  // the loop finishes the estimator and writes the outputs
}  // namespace

int main(int argc, char** argv) {
  ros::init(argc, argv, "mrio", ros::init_options::NoSigintHandler);
  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);
  ros::NodeHandle nh, pnh("~");
  mrio::LiveNodeOptions o;
  pnh.param<std::string>("config", o.config_path, o.config_path);
  pnh.param<std::string>("estimator", o.estimator, o.estimator);
  pnh.param<std::string>("output_dir", o.output_dir, o.output_dir);
  pnh.param<std::string>("odom_frame", o.odom_frame, o.odom_frame);
  pnh.param<bool>("publish_tf", o.publish_tf, o.publish_tf);
  pnh.param<double>("max_delay", o.max_delay_s, o.max_delay_s);
  pnh.param<double>("probe", o.probe_s, o.probe_s);
  pnh.param<double>("probe_timeout", o.probe_timeout_s, o.probe_timeout_s);
  try {
    mrio::LiveNode node(nh, o);
    return node.run(g_stop);
  } catch (const std::exception& e) {
    ROS_FATAL("mrio: %s", e.what());
    return 1;
  }
}
