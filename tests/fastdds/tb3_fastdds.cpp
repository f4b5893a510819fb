// A simulated TurtleBot3 Burger on eProsima Fast DDS 2.x, with the topics, types, QoS
// and participant settings a ROS 2 node on rmw_fastrtps_cpp (Humble or Jazzy) puts on
// the wire: the Fast DDS robot of tests/test_fastdds_robots.py (docs/robots.md, "Fast DDS
// robots").
//
//   tb3_fastdds --namespace NS [--domain D] [--pose X,Y,YAW] [--stamped]
//               [--distro humble|jazzy] [--local] [--max-time S] [--truth FILE]
//
// Robot (as turtlebot3_node and the OpenCR firmware): a unicycle; a command is sent to the
// board as int32(v * 100), int32(w * 100) (whole cm/s and 0.01 rad/s, toward zero) and
// clamped there to 0.22 m/s and 2.84 rad/s; it is kept until the next one (no timeout).
// Odometry at 30 Hz on rt/<ns>/odom (nav_msgs/Odometry, frame odom, child base_footprint,
// zero covariance as turtlebot3_node), its origin the start pose. cmd_vel on
// rt/<ns>/cmd_vel, Twist or (--stamped, Jazzy's TurtleBot3) TwistStamped.
//
// DDS (rmw_fastrtps_shared_cpp participant.cpp, qos.cpp; rmw_fastrtps_cpp publisher.cpp,
// subscription.cpp): participant name and USER_DATA "enclave=/;", builtin histories
// PREALLOCATED_WITH_REALLOC; endpoints reliable, volatile, keep last 10 (ROS 2's default
// profile), synchronous publish mode, PREALLOCATED_WITH_REALLOC, data sharing off, no type
// object or type information in discovery. --distro jazzy also sets the representation to
// XCDR1 on writers and readers and USER_DATA "typehash=RIHS01_<hash>;" on endpoints;
// humble leaves Fast DDS's default representation. Transport: UDPv4 only (rmw adds shared
// memory, which only Fast DDS peers use). --local: Jazzy's ROS_AUTOMATIC_DISCOVERY_RANGE
// =LOCALHOST (no multicast, unicast discovery to 127.0.0.1) and only the 127.0.0.1
// interface.
//
// Events (matches, incompatible QoS) are lines on stderr; SIGTERM/SIGINT end the run, and
// --truth gets {"namespace", "start", "commands", "last_command", "trajectory": [[t, x, y,
// heading], ...]} (t: seconds since the epoch), as `buvc turtlebot --truth` writes.

#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/DataWriterListener.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastrtps/config.h>
#include <fastrtps/utils/IPLocator.h>

#include "tb3PubSubTypes.h"

using namespace eprosima::fastdds::dds;
namespace rtps = eprosima::fastrtps::rtps;
namespace geo = geometry_msgs::msg::dds_;
namespace nav = nav_msgs::msg::dds_;

namespace {

constexpr double MAX_SPEED = 0.22;      // m/s, the Burger (OpenCR firmware limit)
constexpr double MAX_TURN_RATE = 2.84;  // rad/s
constexpr double ODOM_RATE = 30.0;      // Hz

// REP-2011 type hashes (Jazzy), as rosidl computes them; tests/test_fastdds_robots.py
// checks them against rosbags' Typestore.hash_rihs01.
constexpr const char* HASH_ODOMETRY =
    "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0";
constexpr const char* HASH_TWIST =
    "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a";
constexpr const char* HASH_TWIST_STAMPED =
    "RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64";

std::atomic<bool> g_stop{false};

void on_signal(int) { g_stop = true; }

void event(const std::string& line) {
  std::fprintf(stderr, "%s\n", line.c_str());
  std::fflush(stderr);
}

// What turtlebot3_node sends the board (int32(v * 100)) and the board's clamp: whole
// cm/s and 0.01 rad/s toward zero. Non-finite or huge values (undefined for the cast)
// become 0 here.
double firmware_speed(double value, double limit) {
  if (!std::isfinite(value) || std::fabs(value) > 1e6) return 0.0;
  const int32_t units = static_cast<int32_t>(value * 100);
  return std::fmin(std::fmax(units / 100.0, -limit), limit);
}

struct Pose {
  double x, y, th;
};

// Exact unicycle motion over dt at constant (v, w).
Pose arc(const Pose& p, double v, double w, double dt) {
  if (std::fabs(w) < 1e-9) return {p.x + v * dt * std::cos(p.th), p.y + v * dt * std::sin(p.th), p.th};
  const double th2 = p.th + w * dt;
  return {p.x + v / w * (std::sin(th2) - std::sin(p.th)),
          p.y - v / w * (std::cos(th2) - std::cos(p.th)), std::remainder(th2, 2 * M_PI)};
}

double wall_time() {
  using namespace std::chrono;
  return duration<double>(system_clock::now().time_since_epoch()).count();
}

std::vector<rtps::octet> bytes(const std::string& s) { return {s.begin(), s.end()}; }

struct Options {
  std::string ns;
  int domain = 0;
  Pose start{0, 0, 0};
  bool stamped = false;
  bool jazzy = false;
  bool local = false;
  double max_time = -1;
  std::string truth;
};

[[noreturn]] void usage(const std::string& why) {
  std::fprintf(stderr, "tb3_fastdds: error: %s\n", why.c_str());
  std::exit(2);
}

Options parse(int argc, char** argv) {
  Options o;
  if (const char* d = std::getenv("ROS_DOMAIN_ID")) o.domain = std::atoi(d);
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) usage(a + " needs a value");
      return argv[++i];
    };
    if (a == "--namespace") o.ns = value();
    else if (a == "--domain") o.domain = std::atoi(value().c_str());
    else if (a == "--pose") {
      const std::string v = value();
      if (std::sscanf(v.c_str(), "%lf,%lf,%lf", &o.start.x, &o.start.y, &o.start.th) != 3)
        usage("--pose wants X,Y,YAW, got '" + v + "'");
    } else if (a == "--stamped") o.stamped = true;
    else if (a == "--distro") {
      const std::string v = value();
      if (v != "humble" && v != "jazzy") usage("--distro is humble or jazzy, got '" + v + "'");
      o.jazzy = v == "jazzy";
    } else if (a == "--local") o.local = true;
    else if (a == "--max-time") o.max_time = std::atof(value().c_str());
    else if (a == "--truth") o.truth = value();
    else usage("unknown option '" + a + "'");
  }
  if (o.ns.empty()) usage("--namespace NS is required");
  if (o.domain < 0 || o.domain > 232) usage("--domain must be in 0..232");
  return o;
}

DomainParticipantQos participant_qos(const Options& o) {
  DomainParticipantQos qos = DomainParticipantFactory::get_instance()->get_default_participant_qos();
  qos.name("/");
  qos.user_data().data_vec(bytes(std::string("enclave=/;") + '\0'));
  qos.wire_protocol().builtin.readerHistoryMemoryPolicy = rtps::PREALLOCATED_WITH_REALLOC_MEMORY_MODE;
  qos.wire_protocol().builtin.writerHistoryMemoryPolicy = rtps::PREALLOCATED_WITH_REALLOC_MEMORY_MODE;
  auto udp = std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>();
  qos.transport().use_builtin_transports = false;
  if (o.local) {
    udp->interfaceWhiteList.emplace_back("127.0.0.1");
    udp->maxInitialPeersRange = 32;
    qos.wire_protocol().builtin.metatrafficMulticastLocatorList.clear();
    qos.wire_protocol().builtin.metatrafficUnicastLocatorList.push_back(rtps::Locator_t());
    rtps::Locator_t peer;
    rtps::IPLocator::setIPv4(peer, "127.0.0.1");
    qos.wire_protocol().builtin.initialPeersList.push_back(peer);
  }
  qos.transport().user_transports.push_back(udp);
  return qos;
}

template <typename EntityQos>
void ros_default_profile(EntityQos& qos, const Options& o, const char* hash) {
  qos.reliability().kind = RELIABLE_RELIABILITY_QOS;
  qos.durability().kind = VOLATILE_DURABILITY_QOS;
  qos.history().kind = KEEP_LAST_HISTORY_QOS;
  qos.history().depth = 10;
  qos.endpoint().history_memory_policy = rtps::PREALLOCATED_WITH_REALLOC_MEMORY_MODE;
  qos.data_sharing().off();
  if (o.jazzy) qos.user_data().data_vec(bytes(std::string("typehash=") + hash + ";"));
}

class CmdListener : public DataReaderListener {
 public:
  void on_subscription_matched(DataReader*, const SubscriptionMatchedStatus& s) override {
    event("cmd_vel matched writers " + std::to_string(s.current_count));
  }
  void on_requested_incompatible_qos(DataReader*, const RequestedIncompatibleQosStatus& s) override {
    event("cmd_vel incompatible qos policy " + std::to_string(s.last_policy_id) +
          (s.last_policy_id == DATAREPRESENTATION_QOS_POLICY_ID ? " DataRepresentation" : ""));
  }
};

class OdomListener : public DataWriterListener {
 public:
  void on_publication_matched(DataWriter*, const PublicationMatchedStatus& s) override {
    event("odom matched readers " + std::to_string(s.current_count));
  }
  void on_offered_incompatible_qos(DataWriter*, const OfferedIncompatibleQosStatus& s) override {
    event("odom incompatible qos policy " + std::to_string(s.last_policy_id));
  }
};

// Every cmd_vel sample that arrived, in order; (v, w) of the last, if any.
int take_commands(DataReader* reader, bool stamped, double& v, double& w) {
  int n = 0;
  SampleInfo info;
  geo::Twist_ twist;
  geo::TwistStamped_ st;
  while (true) {
    auto rc = stamped ? reader->take_next_sample(&st, &info) : reader->take_next_sample(&twist, &info);
    if (rc != ReturnCode_t::RETCODE_OK) break;
    if (!info.valid_data) continue;
    const geo::Twist_& t = stamped ? st.twist() : twist;
    v = t.linear().x();
    w = t.angular().z();
    ++n;
  }
  return n;
}

nav::Odometry_ odometry(double stamp, const Pose& odom, double v, double w) {
  nav::Odometry_ m;
  const double sec = std::floor(stamp);
  m.header().stamp().sec(static_cast<int32_t>(sec));
  m.header().stamp().nanosec(static_cast<uint32_t>((stamp - sec) * 1e9));
  m.header().frame_id("odom");
  m.child_frame_id("base_footprint");
  m.pose().pose().position().x(odom.x);
  m.pose().pose().position().y(odom.y);
  m.pose().pose().orientation().z(std::sin(odom.th / 2));
  m.pose().pose().orientation().w(std::cos(odom.th / 2));
  m.twist().twist().linear().x(v);
  m.twist().twist().angular().z(w);
  return m;
}

void write_truth(const Options& o, int commands, double v, double w,
                 const std::vector<std::array<double, 4>>& trajectory) {
  std::ostringstream js;
  js.precision(17);
  js << "{\"namespace\": \"" << o.ns << "\", \"start\": [" << o.start.x << ", " << o.start.y
     << ", " << o.start.th << "], \"commands\": " << commands << ", \"last_command\": [" << v
     << ", " << w << "], \"trajectory\": [";
  for (size_t i = 0; i < trajectory.size(); ++i) {
    const auto& r = trajectory[i];
    js << (i ? ", [" : "[") << r[0] << ", " << r[1] << ", " << r[2] << ", " << r[3] << "]";
  }
  js << "]}\n";
  const std::string tmp = o.truth + ".tmp";
  std::ofstream(tmp) << js.str();
  std::rename(tmp.c_str(), o.truth.c_str());
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = parse(argc, argv);
  std::signal(SIGTERM, on_signal);
  std::signal(SIGINT, on_signal);

  auto* factory = DomainParticipantFactory::get_instance();
  DomainParticipant* participant = factory->create_participant(o.domain, participant_qos(o));
  if (participant == nullptr) usage("cannot create a Fast DDS participant");

  TypeSupport odom_type(new nav::Odometry_PubSubType());
  TypeSupport cmd_type(o.stamped ? static_cast<TopicDataType*>(new geo::TwistStamped_PubSubType())
                                 : new geo::Twist_PubSubType());
  for (TypeSupport* t : {&odom_type, &cmd_type}) {  // rmw_fastrtps: none in discovery
    (*t)->auto_fill_type_object(false);
    (*t)->auto_fill_type_information(false);
    t->register_type(participant);
  }
  Topic* odom_topic = participant->create_topic("rt/" + o.ns + "/odom", odom_type.get_type_name(),
                                                TOPIC_QOS_DEFAULT);
  Topic* cmd_topic = participant->create_topic("rt/" + o.ns + "/cmd_vel", cmd_type.get_type_name(),
                                               TOPIC_QOS_DEFAULT);
  Publisher* publisher = participant->create_publisher(PUBLISHER_QOS_DEFAULT);
  Subscriber* subscriber = participant->create_subscriber(SUBSCRIBER_QOS_DEFAULT);

  DataWriterQos wqos = publisher->get_default_datawriter_qos();
  ros_default_profile(wqos, o, HASH_ODOMETRY);
  wqos.publish_mode().kind = SYNCHRONOUS_PUBLISH_MODE;
  DataReaderQos rqos = subscriber->get_default_datareader_qos();
  ros_default_profile(rqos, o, o.stamped ? HASH_TWIST_STAMPED : HASH_TWIST);
  if (o.jazzy) {  // rmw_fastrtps_shared_cpp qos.cpp: "always XCDR1"
    wqos.representation().m_value = {XCDR_DATA_REPRESENTATION};
    rqos.type_consistency().representation.m_value = {XCDR_DATA_REPRESENTATION};
  }
  OdomListener odom_listener;
  CmdListener cmd_listener;
  DataWriter* odom_out = publisher->create_datawriter(odom_topic, wqos, &odom_listener);
  DataReader* cmd_in = subscriber->create_datareader(cmd_topic, rqos, &cmd_listener);
  if (odom_out == nullptr || cmd_in == nullptr) usage("cannot create the odom writer / cmd_vel reader");
  event("ready " + o.ns + " " + odom_type.get_type_name() + " " + cmd_type.get_type_name() +
        " fastdds " FASTRTPS_VERSION_STR);

  const double dt = 1.0 / ODOM_RATE;
  Pose truth = o.start, odom{0, 0, 0};
  double v = 0, w = 0, asked_v = 0, asked_w = 0;
  int commands = 0;
  std::vector<std::array<double, 4>> trajectory;
  const auto t0 = std::chrono::steady_clock::now();
  for (long k = 0; !g_stop; ++k) {
    const double now = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (o.max_time >= 0 && now >= o.max_time) break;
    const int n = take_commands(cmd_in, o.stamped, asked_v, asked_w);
    if (n > 0) {
      commands += n;
      v = firmware_speed(asked_v, MAX_SPEED);
      w = firmware_speed(asked_w, MAX_TURN_RATE);
    }
    truth = arc(truth, v, w, dt);
    odom = arc(odom, v, w, dt);
    const double stamp = wall_time();
    trajectory.push_back({stamp, truth.x, truth.y, truth.th});
    nav::Odometry_ msg = odometry(stamp, odom, v, w);
    odom_out->write(&msg);
    std::this_thread::sleep_until(t0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                           std::chrono::duration<double>((k + 1) * dt)));
  }
  if (!o.truth.empty()) write_truth(o, commands, v, w, trajectory);
  participant->delete_contained_entities();
  factory->delete_participant(participant);
  event("stopped " + o.ns + " commands " + std::to_string(commands));
  return 0;
}
