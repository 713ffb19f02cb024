#pragma once
// The live ROS 1 node: any estimator of the factory on the robot. It resolves its input exactly
// as `mrio run` resolves a recording (same config file, same discovery rules): the first messages
// of every topic are recorded into a probe bag, and the rig comes from inspectBag + resolveRun on
// it. Then messages are converted as the bag reader converts them, ordered across topics by
// LiveMerger, fed to the estimator, and its outputs published as they come.
#include <ros/ros.h>
#include <sensor_msgs/FluidPressure.h>
#include <sensor_msgs/Imu.h>
#include <sensor_msgs/PointCloud2.h>
#include <tf2_msgs/TFMessage.h>

#include <csignal>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "mrio/core/trajectory.h"
#include "mrio/drivers/live_merger.h"
#include "mrio/estimators/estimator.h"
#include "mrio/pipeline/run_config.h"

namespace mrio {

struct LiveNodeOptions {
  std::string config_path;  ///< run-config YAML ("" = built-in defaults, everything discovered)
  std::string estimator;    ///< overrides the config's estimator when set
  std::string output_dir;   ///< "" = none; else trajectory.tum, summary.json at shutdown
  std::string odom_frame = "odom";
  bool publish_tf = true;         ///< odom -> body on /tf from the real-time output
  double max_delay_s = 0.3;       ///< LiveMerger: how long a silent topic may hold the others back
  double probe_s = 1.0;           ///< [s] of IMU data to collect before resolving the rig
  double probe_timeout_s = 60.0;  ///< wall time to wait for the configured topics' first messages
};

class LiveNode {
 public:
  LiveNode(ros::NodeHandle& nh, const LiveNodeOptions& options);
  /// Spins until shutdown, then finishes the estimator and writes the outputs. Returns the exit code.
  int run(const volatile std::sig_atomic_t& stop_requested);

 private:
  using ImuPtr = sensor_msgs::Imu::ConstPtr;
  using CloudPtr = sensor_msgs::PointCloud2::ConstPtr;
  using PressurePtr = sensor_msgs::FluidPressure::ConstPtr;
  void subscribe(const std::string& topic, const std::string& datatype);
  void discoverTopics();
  bool probeComplete(std::string* missing) const;
  bool extrinsicsInConfig() const;
  void resolve();
  void onImu(const std::string& topic, const ImuPtr& msg);
  void onCloud(const std::string& topic, const CloudPtr& msg);
  void onPressure(const PressurePtr& msg);
  void onTfStatic(const tf2_msgs::TFMessage::ConstPtr& msg);
  void feed(int stream, const std::string& topic, BagMessage message);
  void process(bool drain);
  void publishAll(const std::vector<EstimatorOutput>& outputs);
  void publish(const EstimatorOutput& out);
  void writeOutputs(const std::string& error);

  ros::NodeHandle& nh_;
  LiveNodeOptions options_;
  RunConfig config_;
  std::vector<ros::Subscriber> subscribers_;
  std::map<std::string, std::string> subscribed_;  ///< topic -> datatype
  ros::Publisher odom_pub_, smoothed_pub_, tf_pub_;

  // Probe phase: the first messages, in arrival order, replayed once the rig is known.
  struct Probed {
    std::string topic;
    ImuPtr imu;
    CloudPtr cloud;
    PressurePtr pressure;
  };
  std::vector<Probed> probed_;
  std::vector<tf2_msgs::TFMessage::ConstPtr> tf_static_;
  std::map<std::string, int> probe_counts_;
  std::set<std::string> clouds_with_fields_;  ///< topics that sent a cloud saying its layout
  std::optional<Timestamp> first_imu_, last_imu_;
  std::optional<Timestamp> last_tf_stamp_;

  // Running phase.
  bool resolved_ = false;
  std::optional<ResolvedRun> run_;
  std::string imu_topic_, pressure_topic_;
  std::map<std::string, int> radar_ids_;  ///< cloud topic -> radar_id
  std::unique_ptr<Estimator> estimator_;
  std::unique_ptr<LiveMerger> merger_;
  Trajectory realtime_, smoothed_;
  std::int64_t imu_nonfinite_ = 0, nan_points_ = 0, bad_clouds_ = 0, bad_pressures_ = 0;
};

}  // namespace mrio
