#pragma once
// An append-only file of Protobuf records that survives a crash at any point.
//
// Layout (all integers little-endian):
//
//   file header, 16 bytes:
//     magic    8 bytes  51 4E 52 45 43 0D 0A 1A ("QNREC\r\n\x1a": a text-mode copy or a
//                       truncated download mangles the CR LF or the ^Z, so it is noticed)
//     version  uint32   kFormatVersion
//     kind     uint32   what the records are, chosen by the caller (kFootholdSamples, ...),
//                       so that one kind's file is refused where another is expected
//   then records, each:
//     length   uint32   payload bytes, at most kMaxRecordBytes
//     crc      uint32   CRC-32 (IEEE 802.3) of the 4 length bytes followed by the payload
//     payload  length bytes, one serialized protobuf message
//
// The CRC covers the length as well as the payload: a corrupted length is caught even when it
// stays in range, and a tail of zeros (what a crash can leave when the file size reached the
// disk before the data) is not taken for empty records, as the CRC of 00 00 00 00 is not 0.
//
// A reader stops at the first record that is torn or corrupt and reports it; everything before
// it is intact. A writer opening an existing file cuts such a tail off, so appends continue
// right after the intact prefix.

#include <google/protobuf/message_lite.h>

#include <cstddef>
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace quadnav::records {

/// A record file that cannot be used: missing, unreadable, not a record file, another kind or
/// version, or an I/O failure. what() names the path and what was wrong. A torn or corrupt
/// tail is not an error but a ReadResult::problem.
class RecordError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A four-character code as a kind tag; its bytes read as the four characters in a hex dump.
constexpr uint32_t fourcc(char a, char b, char c, char d) {
  return static_cast<uint32_t>(static_cast<unsigned char>(a)) |
         static_cast<uint32_t>(static_cast<unsigned char>(b)) << 8 |
         static_cast<uint32_t>(static_cast<unsigned char>(c)) << 16 |
         static_cast<uint32_t>(static_cast<unsigned char>(d)) << 24;
}

/// Files of quadnav.records.FootholdSample: the foothold experience buffer.
inline constexpr uint32_t kFootholdSamples = fourcc('F', 'T', 'H', 'D');
/// Files of quadnav.records.EpisodeRecord: episode results.
inline constexpr uint32_t kEpisodes = fourcc('E', 'P', 'I', 'S');

/// The layout version this code writes and the only one it reads.
inline constexpr uint32_t kFormatVersion = 1;
/// Bytes of the file header.
inline constexpr size_t kFileHeaderBytes = 16;
/// Bytes in front of each payload: length and CRC.
inline constexpr size_t kRecordHeaderBytes = 8;
/// The largest payload a record may have (16 MiB). A longer length field is corruption, so a
/// damaged file cannot make a reader allocate more than this.
inline constexpr uint32_t kMaxRecordBytes = 16u << 20;

/// The CRC-32 of IEEE 802.3 (zlib's crc32) of `size` bytes at `data`, continuing from
/// `previous`, the CRC of the bytes before them (0 to start): crc32(b, crc32(a)) is the CRC of
/// a followed by b.
uint32_t crc32(const void* data, size_t size, uint32_t previous = 0);
/// crc32() of a byte string.
inline uint32_t crc32(std::string_view bytes, uint32_t previous = 0) {
  return crc32(bytes.data(), bytes.size(), previous);
}

/// "'FTHD'" for a kind of four printable characters, "0x12345678" otherwise.
std::string kind_name(uint32_t kind);

/// What a pass over a record file found.
struct ReadResult {
  /// Intact records read.
  uint64_t records = 0;
  /// Bytes of the file header and those records: the offset where the next record goes.
  uint64_t intact_bytes = 0;
  /// Bytes after the intact prefix that are torn or corrupt; 0 when the file is clean or the
  /// pass was stopped early.
  uint64_t dropped_bytes = 0;
  /// The size of the file when the pass began.
  uint64_t file_bytes = 0;
  /// Why the pass ended before the end of the file, e.g. "record 57 at byte 12345: CRC
  /// mismatch (...)"; empty when every byte was read as intact records or the pass was stopped.
  std::string problem;
  /// True when the record callback asked to stop before the end.
  bool stopped = false;

  /// True when no torn or corrupt record was found.
  bool clean() const { return problem.empty(); }
};

/// Called with each intact record's payload and its index (0 for the first record). The
/// payload is valid only during the call. Returns false to stop after this record.
using RecordCallback = std::function<bool(std::string_view payload, uint64_t index)>;

/// Reads the records of the file at `path` in order, calling `on_record` for each intact one,
/// until the end of the file, the first torn or corrupt record (reported in the result, not
/// passed on) or `on_record` returning false. Throws RecordError when the file is missing or
/// unreadable, its header is short or wrong, or it holds another kind than `kind`. A file being
/// appended to is read up to its size at the start; a record being written then shows as a
/// torn tail.
ReadResult read_records(const std::string& path, uint32_t kind, const RecordCallback& on_record);

/// Every intact record of `path` parsed as `Msg`. A whole, CRC-valid payload that does not
/// parse (a record its writer could not read back, say with a string cut inside a character)
/// is skipped and the records after it are read, as a RecordWriter keeps it and appends after
/// it; `result->problem` names the first such record and counts the others. Throws as
/// read_records(). `result`, when given, receives what the pass found (`records`: those
/// parsed).
template <class Msg>
std::vector<Msg> read_all(const std::string& path, uint32_t kind, ReadResult* result = nullptr);

/// How a RecordWriter makes appends durable.
struct WriterOptions {
  /// fdatasync after every this many appends. 1 (the default) means a crash loses at most the
  /// record being appended; n loses at most n; 0 syncs only in sync() and close().
  uint32_t sync_every = 1;
};

/// Appends records to one record file. Holds an exclusive lock (flock) on it, so a second
/// writer on the same file is refused. Not thread-safe: one thread appends. Move-only;
/// destruction closes as close() does but cannot report a failure, so call close() where that
/// matters.
class RecordWriter final {
 public:
  /// Opens the record file at `path` for appending, creating it with a header for `kind` when
  /// it does not exist (the header is written to a temporary file that is then linked into
  /// place, so no reader ever sees a file without a whole header). An existing file's header
  /// must be a record file of `kind` and kFormatVersion; its records are scanned and a torn
  /// or corrupt tail is truncated away (recovered() tells what was kept and dropped). Throws
  /// RecordError naming `path` when the header is wrong, another writer holds the file, or a
  /// system call fails.
  static RecordWriter open(const std::string& path, uint32_t kind, WriterOptions options = {});

  RecordWriter(RecordWriter&& other) noexcept;
  RecordWriter& operator=(RecordWriter&& other) noexcept;
  RecordWriter(const RecordWriter&) = delete;
  RecordWriter& operator=(const RecordWriter&) = delete;
  ~RecordWriter();

  /// Appends `msg` as one record (length, CRC and payload in one write) and syncs as
  /// WriterOptions::sync_every says. Throws RecordError when the message is larger than
  /// kMaxRecordBytes, cannot be serialized, or the write or sync fails; a failed write is cut
  /// off again so the file stays intact. After a failure that could not be undone the writer
  /// refuses further appends.
  void append(const google::protobuf::MessageLite& msg);
  /// fdatasync now, so every record appended so far survives a crash. Throws RecordError.
  void sync();
  /// Syncs and closes the file; throws RecordError when that fails. Further appends throw.
  void close();

  /// True until close() (or a move from this writer).
  bool is_open() const { return fd_ >= 0; }
  const std::string& path() const { return path_; }
  uint32_t kind() const { return kind_; }
  /// Records in the file: those kept when it was opened plus those appended since.
  uint64_t records() const { return records_; }
  /// Size of the file in bytes.
  uint64_t bytes() const { return end_; }
  /// What opening found: the intact records kept and the torn or corrupt bytes cut off (a new
  /// file shows 0 records and no problem).
  const ReadResult& recovered() const { return recovered_; }

 private:
  RecordWriter() = default;
  void close_quietly() noexcept;
  [[noreturn]] void fail(const std::string& what) const;

  std::string path_;
  uint32_t kind_ = 0;
  WriterOptions options_;
  int fd_ = -1;
  uint64_t end_ = 0;
  uint64_t records_ = 0;
  uint32_t unsynced_ = 0;
  bool broken_ = false;
  ReadResult recovered_;
  std::string frame_;  // reused buffer for one record's bytes
};

template <class Msg>
std::vector<Msg> read_all(const std::string& path, uint32_t kind, ReadResult* result) {
  std::vector<Msg> out;
  uint64_t offset = kFileHeaderBytes;  // of the record being parsed
  uint64_t index = 0;
  uint64_t unparsable = 0;
  std::string first_unparsable;
  ReadResult pass = read_records(path, kind, [&](std::string_view payload, uint64_t) {
    Msg msg;
    if (msg.ParseFromArray(payload.data(), static_cast<int>(payload.size()))) {
      out.push_back(std::move(msg));
    } else if (unparsable++ == 0) {
      first_unparsable = "record " + std::to_string(index) + " at byte " + std::to_string(offset) +
                         ": payload does not parse as " + Msg().GetTypeName();
    }
    offset += kRecordHeaderBytes + payload.size();
    ++index;
    return true;
  });
  if (unparsable > 0) {
    const std::string skipped = unparsable == 1
                                    ? "; skipped"
                                    : "; skipped, with " + std::to_string(unparsable - 1) + " more";
    pass.problem = pass.problem.empty() ? first_unparsable + skipped
                                        : first_unparsable + skipped + "; then " + pass.problem;
  }
  pass.records = out.size();
  if (result != nullptr) *result = std::move(pass);
  return out;
}

}  // namespace quadnav::records
