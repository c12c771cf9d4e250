// Fuzz target: the record file reader and recovery on arbitrary file contents, each payload
// parsed as the messages of idl/records.proto.
//
// A record file is outside input (a crash, a full disk or a copy can leave anything): reading
// it returns the intact prefix and names the problem, or throws RecordError for a file that is
// not a record file of that kind; a writer opening it cuts the damaged tail off so that a second
// read is clean. Nothing else may happen.

#include <fcntl.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

#include <google/protobuf/stubs/logging.h>

#include "quadnav/services/record_file.hpp"
#include "records.pb.h"

namespace {

namespace records = quadnav::records;

// aborts, so libFuzzer keeps the input, when a promise of the reader is broken
void expect(bool ok, const char* broken) {
  if (ok) return;
  std::fprintf(stderr, "records_fuzz: broken: %s\n", broken);
  std::abort();
}

// the reader takes paths: one file per fuzzing process, removed after each input. In memory
// (/dev/shm) unless TMPDIR says otherwise: rewriting a file on ext4 flushes it on every input.
const std::string& input_path() {
  static const std::string path = [] {
    const char* tmpdir = std::getenv("TMPDIR");
    std::string dir = tmpdir != nullptr && *tmpdir != '\0' ? tmpdir : "/tmp";
    if (tmpdir == nullptr && ::access("/dev/shm", W_OK) == 0) dir = "/dev/shm";
    return dir + "/quadnav_records_fuzz." + std::to_string(::getpid()) + ".rec";
  }();
  return path;
}

std::string read_file(const std::string& path) {
  std::string out;
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return out;
  char buffer[4096];
  for (ssize_t n; (n = ::read(fd, buffer, sizeof buffer)) > 0;)
    out.append(buffer, static_cast<size_t>(n));
  ::close(fd);
  return out;
}

void write_file(const std::string& path, std::string_view bytes) {
  const char* data = bytes.data();
  const size_t size = bytes.size();
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
  if (fd < 0) {
    std::perror(path.c_str());
    std::abort();
  }
  size_t done = 0;
  while (done < size) {
    const ssize_t n = ::write(fd, data + done, size - done);
    if (n <= 0) {
      std::perror(path.c_str());
      std::abort();
    }
    done += static_cast<size_t>(n);
  }
  ::close(fd);
}

// what record_file.hpp promises of a pass over a file of `size` bytes
void check_result(const records::ReadResult& r, size_t size) {
  expect(r.file_bytes == size, "file_bytes is the file's size");
  expect(r.intact_bytes >= records::kFileHeaderBytes && r.intact_bytes <= size,
         "intact_bytes lies between the header and the end");
  expect(!r.clean() || r.dropped_bytes == 0, "a clean pass drops nothing");
  expect(r.clean() || r.intact_bytes + r.dropped_bytes == size,
         "intact and dropped bytes make up the file");
  expect(r.records * records::kRecordHeaderBytes <= r.intact_bytes,
         "each record has its header in the intact bytes");
}

template <class Msg>
void read_as(const std::string& path, uint32_t kind, size_t size) {
  // the framing alone, every intact payload parsed as both messages
  records::ReadResult framing;
  try {
    framing = records::read_records(path, kind, [](std::string_view p, uint64_t) {
      quadnav::records::EpisodeRecord episode;
      quadnav::records::FootholdSample sample;
      (void)episode.ParseFromArray(p.data(), static_cast<int>(p.size()));
      (void)sample.ParseFromArray(p.data(), static_cast<int>(p.size()));
      return true;
    });
  } catch (const records::RecordError&) {
    return;  // not a record file of this kind
  }
  check_result(framing, size);

  // as the trainers and the bench read them: a payload that does not parse is skipped
  records::ReadResult parsed;
  const auto messages = records::read_all<Msg>(path, kind, &parsed);
  check_result(parsed, size);
  expect(messages.size() == parsed.records, "read_all returns the records it counts");
  expect(parsed.records <= framing.records, "read_all reads no more than the framing holds");

  const records::ReadResult first =
      records::read_records(path, kind, [](std::string_view, uint64_t) { return false; });
  expect(first.records == (framing.records > 0 ? 1u : 0u), "a stopped pass ends after one record");

  // recovery: a writer keeps the intact records and cuts the rest off, copying it aside first:
  // exactly the bytes it cuts
  const std::string before = read_file(path);
  const std::string aside = path + ".damaged.1";
  records::RecordWriter writer = records::RecordWriter::open(path, kind, {.sync_every = 0});
  const uint64_t kept = writer.recovered().records;
  const bool kept_aside = writer.recovered().problem.find("kept in " + aside) != std::string::npos;
  writer.close();
  expect(kept_aside == (framing.intact_bytes < size), "whatever the writer cuts, it keeps aside");
  if (kept_aside) {
    expect(read_file(aside) == before.substr(framing.intact_bytes),
           "the bytes kept aside are those the writer cut off");
    ::unlink(aside.c_str());
  } else {
    expect(::access(aside.c_str(), F_OK) != 0, "nothing is kept aside unless the writer says so");
  }
  const records::ReadResult after =
      records::read_records(path, kind, [](std::string_view, uint64_t) { return true; });
  if (kept != framing.records || !after.clean() || after.records != kept ||
      after.file_bytes != framing.intact_bytes) {
    std::fprintf(stderr, "records_fuzz: %llu intact records, the writer kept %llu, then %llu: %s\n",
                 static_cast<unsigned long long>(framing.records),
                 static_cast<unsigned long long>(kept),
                 static_cast<unsigned long long>(after.records), after.problem.c_str());
    std::abort();
  }
}

// `data` with the CRC of every whole record recomputed, so that mutated payloads get past the
// CRC check to the Protobuf parsers
std::string with_valid_crcs(const uint8_t* data, size_t size) {
  std::string bytes(reinterpret_cast<const char*>(data), size);
  const auto le32 = [&](size_t at) {
    uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= uint32_t{static_cast<unsigned char>(bytes[at + i])} << (8 * i);
    return v;
  };
  size_t offset = records::kFileHeaderBytes;
  while (offset + records::kRecordHeaderBytes <= size) {
    const uint32_t length = le32(offset);
    if (length > size - offset - records::kRecordHeaderBytes) break;
    const std::string_view length_le(bytes.data() + offset, 4);
    const std::string_view payload(bytes.data() + offset + records::kRecordHeaderBytes, length);
    const uint32_t crc = records::crc32(payload, records::crc32(length_le));
    for (int i = 0; i < 4; ++i) bytes[offset + 4 + i] = static_cast<char>((crc >> (8 * i)) & 0xFFu);
    offset += records::kRecordHeaderBytes + length;
  }
  return bytes;
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  // a string field of invalid UTF-8 fails the parse, which is checked; the log line is noise
  google::protobuf::SetLogHandler(nullptr);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string& path = input_path();
  const std::string repaired = with_valid_crcs(data, size);
  for (const std::string_view bytes :
       {std::string_view(reinterpret_cast<const char*>(data), size), std::string_view(repaired)}) {
    // rewritten before each pass: the writer in read_as() may have cut it
    write_file(path, bytes);
    read_as<quadnav::records::EpisodeRecord>(path, records::kEpisodes, size);
    write_file(path, bytes);
    read_as<quadnav::records::FootholdSample>(path, records::kFootholdSamples, size);
  }
  ::unlink(path.c_str());
  return 0;
}
