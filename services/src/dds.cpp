#include "quadnav/services/dds.hpp"

#include <map>
#include <mutex>

namespace quadnav::services {
namespace {

// domains created in this process, so participants on one domain share its configuration and
// the domain lives until its last participant goes
std::mutex& domain_mutex() {
  static std::mutex mutex;
  return mutex;
}

std::map<uint32_t, std::weak_ptr<Entity>>& domains() {
  static std::map<uint32_t, std::weak_ptr<Entity>> table;
  return table;
}

std::shared_ptr<Entity> acquire_domain(uint32_t domain_id, const std::string& config_xml) {
  std::lock_guard lock(domain_mutex());
  auto& slot = domains()[domain_id];
  if (auto existing = slot.lock()) return existing;
  const dds_entity_t d =
      dds_create_domain(domain_id, config_xml.empty() ? nullptr : config_xml.c_str());
  if (d < 0) {
    throw DdsError("cannot create DDS domain " + std::to_string(domain_id) +
                       " (Cyclone rejected its configuration; its own message is above)",
                   d);
  }
  auto domain = std::make_shared<Entity>(d);
  slot = domain;
  return domain;
}

}  // namespace

DdsError::DdsError(const std::string& what, dds_return_t code)
    : std::runtime_error(what + ": " + dds_strretcode(code)), code_(code) {}

Entity& Entity::operator=(Entity&& other) noexcept {
  if (this != &other) {
    reset();
    handle_ = other.handle_;
    other.handle_ = 0;
  }
  return *this;
}

void Entity::reset() {
  if (handle_ > 0) dds_delete(handle_);
  handle_ = 0;
}

Participant::Participant(uint32_t domain_id, const std::string& config_xml)
    : domain_id_(domain_id), domain_(acquire_domain(domain_id, config_xml)) {
  const dds_entity_t p = dds_create_participant(domain_id, nullptr, nullptr);
  if (p < 0) {
    throw DdsError("cannot create a participant on DDS domain " + std::to_string(domain_id), p);
  }
  participant_ = Entity(p);
}

Participant::~Participant() {
  participant_.reset();
  std::lock_guard lock(domain_mutex());
  domain_.reset();
}

void stamp_header(msg::Header& header, const HeaderStamp& stamp, uint64_t seq) {
  header.contract_version = static_cast<uint16_t>(msg::kContractVersion);
  set_field(header.source, stamp.source);
  header.seq = seq;
  if (stamp.clock != nullptr) {
    header.stamp_ns = stamp.clock->now_ns();
    header.clock = stamp.clock->msg_kind();
  } else {
    header.stamp_ns = Clock::wall_ns();
    header.clock = quadnav_msg_CLOCK_WALL;
  }
}

GuardCondition::GuardCondition(const Participant& participant) {
  const dds_entity_t g = dds_create_guardcondition(participant.handle());
  if (g < 0) throw DdsError("cannot create a guard condition", g);
  guard_ = Entity(g);
}

void GuardCondition::trigger() { dds_set_guardcondition(guard_.handle(), true); }
void GuardCondition::clear() { dds_set_guardcondition(guard_.handle(), false); }
bool GuardCondition::triggered() const {
  bool value = false;
  dds_read_guardcondition(guard_.handle(), &value);
  return value;
}

WaitSet::WaitSet(const Participant& participant) {
  const dds_entity_t w = dds_create_waitset(participant.handle());
  if (w < 0) throw DdsError("cannot create a waitset", w);
  waitset_ = Entity(w);
}

void WaitSet::attach_reader_handle(dds_entity_t reader) {
  const dds_entity_t cond = dds_create_readcondition(
      reader, DDS_NOT_READ_SAMPLE_STATE | DDS_ANY_VIEW_STATE | DDS_ANY_INSTANCE_STATE);
  if (cond < 0) throw DdsError("cannot create a read condition", cond);
  conditions_.emplace_back(cond);
  const dds_return_t rc = dds_waitset_attach(waitset_.handle(), cond, cond);
  if (rc < 0) throw DdsError("cannot attach a reader to a waitset", rc);
}

void WaitSet::attach(const GuardCondition& guard) {
  const dds_return_t rc = dds_waitset_attach(waitset_.handle(), guard.handle(), guard.handle());
  if (rc < 0) throw DdsError("cannot attach a guard condition to a waitset", rc);
}

int WaitSet::wait(std::chrono::nanoseconds timeout) {
  const dds_return_t n = dds_waitset_wait(waitset_.handle(), nullptr, 0, timeout.count());
  return n < 0 ? 0 : static_cast<int>(n);
}

}  // namespace quadnav::services
