#include "live_node.h"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <nav_msgs/Odometry.h>
#include <ros/callback_queue.h>
#include <rosbag/bag.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <stdexcept>

#include "bag_common.h"
#include "mrio/core/options_visitor.h"
#include "mrio/estimators/factory/factory.h"
#include "mrio/pipeline/run_pipeline.h"

namespace mrio {

namespace fs = std::filesystem;

namespace {
constexpr int kImuStream = 0;

geometry_msgs::Quaternion toMsg(const Eigen::Quaterniond& q) {
  geometry_msgs::Quaternion m;
  m.x = q.x();
  m.y = q.y();
  m.z = q.z();
  m.w = q.w();
  return m;
}
}  // namespace

LiveNode::LiveNode(ros::NodeHandle& nh, const LiveNodeOptions& options) : nh_(nh), options_(options) {
  if (!options_.config_path.empty()) config_ = loadRunConfig(options_.config_path);
  if (!options_.estimator.empty()) config_.estimator = options_.estimator;
  if (const std::string e = validate(config_.estimators); !e.empty())
    throw std::runtime_error(config_.source + ": " + e);
  if (!estimatorRunsLive(config_.estimator))
    throw std::invalid_argument(
        config_.estimator +
        " smooths a whole recording once it has ended and cannot run live; on the robot "
        "use mrio-window (fixed lag) or mrio-ekf, and smooth the recorded bag afterwards "
        "with `mrio run BAG -e " +
        config_.estimator + "`");
  if (!(options_.max_delay_s >= 0.0) || !(options_.probe_s >= 0.0) || !(options_.probe_timeout_s > 0.0))
    throw std::invalid_argument("~max_delay, ~probe and ~probe_timeout must be >= 0 (timeout > 0)");
  odom_pub_ = nh_.advertise<nav_msgs::Odometry>("mrio/odometry", 100);
  smoothed_pub_ = nh_.advertise<nav_msgs::Odometry>("mrio/odometry_smoothed", 100);
  if (options_.publish_tf) tf_pub_ = nh_.advertise<tf2_msgs::TFMessage>("/tf", 100);
  subscribers_.push_back(nh_.subscribe<tf2_msgs::TFMessage>(
      detail::kTfStaticTopic, 100,
      boost::function<void(const tf2_msgs::TFMessage::ConstPtr&)>([this](const auto& m) { onTfStatic(m); })));
  if (!config_.input.imu_topic.empty()) subscribe(config_.input.imu_topic, detail::kImuType);
  for (const RadarSetup& r : config_.radars) {
    if (!r.input.trigger_topic.empty())
      throw std::runtime_error(
          fmt::format("{}: radar topic {} has a trigger_topic: scans paired with trigger "
                      "headers by seq are supported for recordings (mrio run) only",
                      config_.source, r.input.topic));
    subscribe(r.input.topic, detail::kCloudType);
  }
  if (!config_.input.pressure_topic.empty())
    subscribe(config_.input.pressure_topic, detail::kFluidPressureType);
}

void LiveNode::subscribe(const std::string& topic, const std::string& datatype) {
  if (subscribed_.count(topic)) return;
  subscribed_[topic] = datatype;
  const ros::TransportHints hints = ros::TransportHints().tcpNoDelay();
  if (datatype == detail::kImuType) {
    subscribers_.push_back(nh_.subscribe<sensor_msgs::Imu>(
        topic, 4000,
        boost::function<void(const ImuPtr&)>([this, topic](const ImuPtr& m) { onImu(topic, m); }),
        ros::VoidConstPtr(), hints));
  } else if (datatype == detail::kCloudType) {
    subscribers_.push_back(nh_.subscribe<sensor_msgs::PointCloud2>(
        topic, 1000,
        boost::function<void(const CloudPtr&)>([this, topic](const CloudPtr& m) { onCloud(topic, m); }),
        ros::VoidConstPtr(), hints));
  } else {
    subscribers_.push_back(nh_.subscribe<sensor_msgs::FluidPressure>(
        topic, 1000,
        boost::function<void(const PressurePtr&)>([this](const PressurePtr& m) { onPressure(m); }),
        ros::VoidConstPtr(), hints));
  }
  ROS_INFO("mrio: subscribed to %s (%s)", topic.c_str(), datatype.c_str());
}

// Topics the config leaves to discovery: every advertised Imu (when imu_topic is unset) and
// PointCloud2 (when no radar is listed). resolveRun then applies the recording rules to them.
void LiveNode::discoverTopics() {
  const bool want_imu = config_.input.imu_topic.empty(), want_clouds = config_.radars.empty();
  if (!want_imu && !want_clouds) return;
  ros::master::V_TopicInfo topics;
  if (!ros::master::getTopics(topics)) return;
  for (const ros::master::TopicInfo& t : topics) {
    if ((want_imu && t.datatype == detail::kImuType) || (want_clouds && t.datatype == detail::kCloudType))
      subscribe(t.name, t.datatype);
  }
}

bool LiveNode::extrinsicsInConfig() const {
  if (config_.radars.empty() || !(config_.T_bi || config_.imu_frame == config_.body_frame)) return false;
  return std::all_of(config_.radars.begin(), config_.radars.end(),
                     [](const RadarSetup& r) { return r.T_br; });
}

// Configured topics are waited for (from each radar a cloud that says its layout); discovered ones
// that have not spoken once probe_s of IMU data is in are left out, as offline discovery skips them.
bool LiveNode::probeComplete(std::string* missing) const {
  std::vector<std::string> waiting;
  if (!config_.input.imu_topic.empty() && !probe_counts_.count(config_.input.imu_topic))
    waiting.push_back(config_.input.imu_topic + " (" + detail::kImuType + ")");
  else if (!first_imu_)
    waiting.push_back(std::string("any ") + detail::kImuType + " topic");
  for (const RadarSetup& r : config_.radars)
    if (!clouds_with_fields_.count(r.input.topic))
      waiting.push_back(r.input.topic + " (a " + detail::kCloudType + " with fields)");
  if (config_.radars.empty() && clouds_with_fields_.empty())
    waiting.push_back(std::string("any ") + detail::kCloudType + " topic with fields");
  if (!config_.input.pressure_topic.empty() && !probe_counts_.count(config_.input.pressure_topic))
    waiting.push_back(config_.input.pressure_topic + " (" + detail::kFluidPressureType + ")");
  if (tf_static_.empty() && !extrinsicsInConfig())
    waiting.push_back(
        std::string(detail::kTfStaticTopic) +
        " (for the extrinsics; or give every radar's T_br and imu.T_bi or imu.frame_id in the config)");
  *missing = fmt::format("{}", fmt::join(waiting, ", "));
  return waiting.empty() && toSeconds(*last_imu_ - *first_imu_) >= options_.probe_s;
}

void LiveNode::resolve() {
  // The first messages as a bag, so that the rig is resolved by the code that resolves recordings.
  const fs::path probe = fs::temp_directory_path() / fmt::format("mrio_node_first_messages_{}_{:08x}.bag",
                                                                 ::getpid(), std::random_device{}());
  const ros::Time t0 = ros::Time().fromNSec(static_cast<std::uint64_t>(*first_imu_));
  std::vector<std::string> silent;
  for (const auto& [topic, type] : subscribed_)
    if (type == detail::kCloudType && !clouds_with_fields_.count(topic)) silent.push_back(topic);
  {
    std::lock_guard<std::mutex> lock(detail::bagLifecycleMutex());  // held until ~Bag (see bag_common.h)
    rosbag::Bag bag;
    bag.open(probe.string(), rosbag::bagmode::Write);
    for (const auto& tf : tf_static_) bag.write(detail::kTfStaticTopic, t0, *tf);
    const auto stamp = [&t0](const ros::Time& t) { return t.isZero() ? t0 : t; };
    for (const Probed& p : probed_) {
      if (p.imu) bag.write(p.topic, stamp(p.imu->header.stamp), *p.imu);
      if (p.cloud && clouds_with_fields_.count(p.topic))
        bag.write(p.topic, stamp(p.cloud->header.stamp), *p.cloud);
      if (p.pressure) bag.write(p.topic, stamp(p.pressure->header.stamp), *p.pressure);
    }
    bag.close();
  }
  for (const std::string& topic : silent)
    ROS_WARN("mrio: left out %s: no cloud with fields during the first %.1f s", topic.c_str(),
             options_.probe_s);
  try {
    const BagInventory inventory = inspectBag(probe.string());
    run_ =
        resolveRun(config_, inventory,
                   "set input.ground_truth_topic in the node's config (~config); the node does not use it");
  } catch (const std::exception& e) {
    throw std::runtime_error(
        fmt::format("live input (first messages kept in {}): {}", probe.string(), e.what()));
  }
  std::error_code ec;
  fs::remove(probe, ec);
  imu_topic_ = run_->input.imu_topic;
  pressure_topic_ = run_->input.pressure_topic;
  for (std::size_t i = 0; i < run_->input.radars.size(); ++i)
    radar_ids_[run_->input.radars[i].topic] = static_cast<int>(i);
  estimator_ = createEstimator(config_.estimator, estimatorSettingsFor(config_, run_->rig), run_->rig);
  merger_ = std::make_unique<LiveMerger>(
      1 + static_cast<int>(radar_ids_.size()) + (pressure_topic_.empty() ? 0 : 1), options_.max_delay_s,
      std::max(10.0, 2.0 * options_.max_delay_s));
  for (const std::string& n : run_->notes) ROS_INFO("mrio: %s", n.c_str());
  ROS_INFO("mrio: running %s; effective config: %s", config_.estimator.c_str(),
           effectiveConfigJson(config_, *run_).c_str());
  resolved_ = true;
  std::vector<Probed> replay;
  replay.swap(probed_);
  for (const Probed& p : replay) {
    if (p.imu) onImu(p.topic, p.imu);
    if (p.cloud) onCloud(p.topic, p.cloud);
    if (p.pressure) onPressure(p.pressure);
  }
}

void LiveNode::onImu(const std::string& topic, const ImuPtr& msg) {
  if (!resolved_) {
    probed_.push_back({topic, msg, nullptr, nullptr});
    ++probe_counts_[topic];
    const Timestamp t = detail::fromRosTime(msg->header.stamp);
    if (!first_imu_) first_imu_ = t;
    last_imu_ = std::max(t, last_imu_.value_or(t));
    return;
  }
  if (topic != imu_topic_) return;
  ImuSample s;
  if (!detail::imuSampleOf(*msg, &s)) {
    ++imu_nonfinite_;
    return;
  }
  feed(kImuStream, topic, s);
}

void LiveNode::onCloud(const std::string& topic, const CloudPtr& msg) {
  if (!resolved_) {
    probed_.push_back({topic, nullptr, msg, nullptr});
    ++probe_counts_[topic];
    if (!msg->fields.empty()) clouds_with_fields_.insert(topic);
    return;
  }
  const auto it = radar_ids_.find(topic);
  if (it == radar_ids_.end()) return;
  const RadarTopicConfig& rc = run_->input.radars[static_cast<std::size_t>(it->second)];
  RadarScan scan;
  try {  // one malformed cloud is dropped and counted, not the run
    std::int64_t nonfinite = 0;
    scan = detail::radarScanOf(*msg, rc, it->second, "topic " + topic,
                               "t=" + formatTime(detail::fromRosTime(msg->header.stamp)), &nonfinite);
    nan_points_ += nonfinite;
  } catch (const std::exception& e) {
    ++bad_clouds_;
    ROS_ERROR_THROTTLE(1.0, "mrio: dropped a cloud (%ld so far): %s", static_cast<long>(bad_clouds_),
                       e.what());
    return;
  }
  feed(1 + it->second, topic, std::move(scan));
}

void LiveNode::onPressure(const PressurePtr& msg) {
  const std::string& topic = config_.input.pressure_topic;
  if (!resolved_) {
    probed_.push_back({topic, nullptr, nullptr, msg});
    ++probe_counts_[topic];
    return;
  }
  PressureSample p;
  if (const std::string invalid = detail::pressureSampleOf(*msg, &p); !invalid.empty()) {
    ++bad_pressures_;
    ROS_ERROR_THROTTLE(1.0, "mrio: topic %s: dropped a reading (%ld so far): %s", topic.c_str(),
                       static_cast<long>(bad_pressures_), invalid.c_str());
    return;
  }
  feed(1 + static_cast<int>(radar_ids_.size()), topic, p);
}

void LiveNode::onTfStatic(const tf2_msgs::TFMessage::ConstPtr& msg) {
  if (!resolved_) tf_static_.push_back(msg);
}

void LiveNode::feed(int stream, const std::string& topic, BagMessage message) {
  const Timestamp t = messageTime(message);
  const std::int64_t ahead = merger_->ahead();
  if (!merger_->push(stream, std::move(message))) {
    if (merger_->ahead() > ahead)
      ROS_WARN_THROTTLE(1.0,
                        "mrio: topic %s: dropped a message stamped %s, far ahead of all others (clock jump)",
                        topic.c_str(), formatTime(t).c_str());
    else
      ROS_WARN_THROTTLE(
          1.0,
          "mrio: topic %s: dropped a message stamped %s that arrived after later ones were processed "
          "(%ld so far; raise ~max_delay)",
          topic.c_str(), formatTime(t).c_str(), static_cast<long>(merger_->dropped()));
  }
  process(false);
}

void LiveNode::process(bool drain) {
  BagMessage m;
  while (drain ? merger_->drain(&m) : merger_->pop(&m)) addToEstimator(*estimator_, m);
  publishAll(estimator_->takeOutputs());
}

void LiveNode::publishAll(const std::vector<EstimatorOutput>& outputs) {
  for (std::size_t i = 0; i < outputs.size(); ++i) {
    // Outputs that share a time (ekf-rio updates scan by scan): the last is the state after all.
    const EstimatorOutput& o = outputs[i];
    if (i + 1 < outputs.size() && outputs[i + 1].state.t == o.state.t &&
        outputs[i + 1].smoothed == o.smoothed)
      continue;
    publish(o);
  }
}

void LiveNode::publish(const EstimatorOutput& out) {
  const NavState& s = out.state;
  Trajectory& trajectory = out.smoothed ? smoothed_ : realtime_;
  // One pose per time in the TUM files: a later output of the same time replaces the earlier.
  if (!trajectory.empty() && trajectory.back().t == s.t) trajectory.pop_back();
  trajectory.push_back({s.t, Pose3{s.q_wb, s.p_wb}});
  nav_msgs::Odometry odom;
  odom.header.stamp = detail::toRosTime(s.t, "output state");
  odom.header.frame_id = options_.odom_frame;
  odom.child_frame_id = run_ ? run_->body_frame : config_.body_frame;
  odom.pose.pose.position.x = s.p_wb.x();
  odom.pose.pose.position.y = s.p_wb.y();
  odom.pose.pose.position.z = s.p_wb.z();
  odom.pose.pose.orientation = toMsg(s.q_wb);
  odom.twist.twist.linear.x = s.v_b.x();
  odom.twist.twist.linear.y = s.v_b.y();
  odom.twist.twist.linear.z = s.v_b.z();
  odom.twist.twist.angular.x = s.omega_b.x();
  odom.twist.twist.angular.y = s.omega_b.y();
  odom.twist.twist.angular.z = s.omega_b.z();
  (out.smoothed ? smoothed_pub_ : odom_pub_).publish(odom);
  if (out.smoothed || !options_.publish_tf) return;
  // tf2 drops a transform whose stamp it already holds, with a TF_REPEATED_DATA warning each time.
  if (last_tf_stamp_ && s.t <= *last_tf_stamp_) return;
  last_tf_stamp_ = s.t;
  geometry_msgs::TransformStamped tf;
  tf.header = odom.header;
  tf.child_frame_id = odom.child_frame_id;
  tf.transform.translation.x = s.p_wb.x();
  tf.transform.translation.y = s.p_wb.y();
  tf.transform.translation.z = s.p_wb.z();
  tf.transform.rotation = odom.pose.pose.orientation;
  tf2_msgs::TFMessage msg;
  msg.transforms.push_back(tf);
  tf_pub_.publish(msg);
}

void LiveNode::writeOutputs(const std::string& error) {
  if (options_.output_dir.empty()) return;
  fs::create_directories(options_.output_dir);
  const bool smoother = estimator_ && estimator_->emitsSmoothed();
  writeTum((fs::path(options_.output_dir) / "trajectory.tum").string(), smoother ? smoothed_ : realtime_);
  if (smoother) writeTum((fs::path(options_.output_dir) / "trajectory_realtime.tum").string(), realtime_);
  std::vector<std::string> notes;
  if (estimator_)
    for (const std::string& n : estimator_->notes()) notes.push_back(jsonEscape(n));
  std::ofstream json(fs::path(options_.output_dir) / "summary.json");
  json << "{\n  \"ok\": " << (error.empty() ? "true" : "false")
       << ",\n  \"error\": " << (error.empty() ? std::string("null") : jsonEscape(error))
       << ",\n  \"source\": \"live ROS topics\",\n  \"estimator\": " << jsonEscape(config_.estimator)
       << ",\n  \"states\": " << realtime_.size() << ",\n  \"smoothed_states\": " << smoothed_.size()
       << ",\n  \"late_dropped\": " << (merger_ ? merger_->dropped() : 0)
       << ",\n  \"clock_jumps_dropped\": " << (merger_ ? merger_->ahead() : 0)
       << ",\n  \"imu_nonfinite_dropped\": " << imu_nonfinite_ << ",\n  \"nan_points\": " << nan_points_
       << ",\n  \"malformed_clouds_dropped\": " << bad_clouds_
       << ",\n  \"invalid_pressures_dropped\": " << bad_pressures_ << ",\n  \"estimator_notes\": ["
       << fmt::format("{}", fmt::join(notes, ", "))
       << "],\n  \"config\": " << (run_ ? effectiveConfigJson(config_, *run_) : std::string("null"))
       << "\n}\n";
  ROS_INFO("mrio: wrote %s (%zu states)", options_.output_dir.c_str(),
           smoother ? smoothed_.size() : realtime_.size());
}

int LiveNode::run(const volatile std::sig_atomic_t& stop_requested) {
  const ros::WallTime start = ros::WallTime::now();
  ros::WallTime last_discovery;
  std::string error, missing;
  ros::CallbackQueue& queue = *ros::getGlobalCallbackQueue();
  try {
    while (ros::ok() && !stop_requested) {
      queue.callAvailable(ros::WallDuration(0.01));
      if (resolved_) continue;
      if ((ros::WallTime::now() - last_discovery).toSec() > 0.5) {
        discoverTopics();
        last_discovery = ros::WallTime::now();
      }
      if (probeComplete(&missing)) {
        resolve();
      } else if ((ros::WallTime::now() - start).toSec() > options_.probe_timeout_s) {
        throw std::runtime_error(
            fmt::format("live input: no rig after {:.0f} s (~probe_timeout): waiting for {}",
                        options_.probe_timeout_s, missing.empty() ? "IMU data" : missing));
      }
    }
    if (!resolved_) throw std::runtime_error("stopped before the rig was resolved; waiting for " + missing);
    // What roscpp still holds (the last messages) goes in before the estimator finishes.
    for (int i = 0; i < 100 && !queue.isEmpty(); ++i) queue.callAvailable();
  } catch (const std::exception& e) {
    error = e.what();
    ROS_FATAL("mrio: %s", e.what());
  }
  if (resolved_) {
    try {  // flushed on error too: nothing computed is lost
      process(true);
      estimator_->finish();
      publishAll(estimator_->takeOutputs());
    } catch (const std::exception& e) {
      if (error.empty()) error = e.what();
      ROS_FATAL("mrio: %s", e.what());
    }
  }
  writeOutputs(error);
  return error.empty() ? 0 : 1;
}

}  // namespace mrio
