// Record files: round trips, a cut at every byte of the tail, corrupt bytes and lengths, wrong
// files refused with their path, and a writer killed mid-append leaving only intact records.

#include "quadnav/services/record_file.hpp"

#include <gmock/gmock.h>
#include <google/protobuf/util/message_differencer.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <new>
#include <random>
#include <sstream>

#include "records.pb.h"
#include "test_support.hpp"

// Every allocation goes through here so a test can see the largest one made while it watches.
namespace {
std::atomic<bool> g_watch_allocations{false};
std::atomic<size_t> g_largest_allocation{0};
}  // namespace

void* operator new(std::size_t size) {
  if (g_watch_allocations.load(std::memory_order_relaxed)) {
    size_t seen = g_largest_allocation.load(std::memory_order_relaxed);
    while (size > seen && !g_largest_allocation.compare_exchange_weak(seen, size)) {
    }
  }
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
// not inlined, or GCC sees free() meet a pointer from operator new and warns
[[gnu::noinline]] void operator delete(void* p) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace quadnav::records {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

// A sample with a side x side random frame and random offsets.
FootholdSample make_sample(std::mt19937_64& rng, uint64_t step, uint32_t side = 64) {
  FootholdSample s;
  s.set_width(side);
  s.set_height(side);
  std::string gray(size_t{side} * side, '\0');
  for (char& px : gray) px = static_cast<char>(rng() & 0xFFu);
  s.set_gray(std::move(gray));
  std::uniform_real_distribution<float> offset(-0.05f, 0.05f);
  for (int i = 0; i < 6; ++i) s.add_offset_m(offset(rng));
  s.set_label(static_cast<int32_t>(rng() % 3) - 1);
  s.set_scene_seed(rng());
  s.set_episode(step / 100);
  s.set_step(step);
  s.set_greedy((rng() & 1u) != 0);
  return s;
}

bool same(const FootholdSample& a, const FootholdSample& b) {
  return google::protobuf::util::MessageDifferencer::Equals(a, b);
}

std::string read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream bytes;
  bytes << in.rdbuf();
  return bytes.str();
}

void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  ASSERT_TRUE(out.good()) << path;
}

uint64_t size_of(const std::string& path) {
  std::error_code ec;
  const auto size = std::filesystem::file_size(path, ec);
  return ec ? 0 : size;
}

std::string le32(uint32_t v) {
  std::string out(4, '\0');
  for (int i = 0; i < 4; ++i) out[i] = static_cast<char>((v >> (8 * i)) & 0xFFu);
  return out;
}

// A record frame built by hand, as the format in record_file.hpp describes it.
std::string frame(const std::string& payload) {
  const std::string length = le32(static_cast<uint32_t>(payload.size()));
  return length + le32(crc32(payload, crc32(length))) + payload;
}

class RecordFileTest : public ::testing::Test {
 protected:
  std::string file(const std::string& name) const { return (dir_.path() / name).string(); }

  // Writes `samples` to a new file at `path`; returns the end offset of each record.
  static std::vector<uint64_t> write_file(const std::string& path,
                                          const std::vector<FootholdSample>& samples) {
    auto writer = RecordWriter::open(path, kFootholdSamples, {.sync_every = 0});
    std::vector<uint64_t> ends;
    for (const auto& s : samples) {
      writer.append(s);
      ends.push_back(writer.bytes());
    }
    writer.close();
    return ends;
  }

  static std::vector<FootholdSample> random_samples(size_t count, uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::vector<FootholdSample> out;
    for (size_t i = 0; i < count; ++i) out.push_back(make_sample(rng, i));
    return out;
  }

  quadnav::testing::TempDir dir_;
};

// The CRC one bit at a time, straight from the definition.
uint32_t crc32_bitwise(std::string_view bytes) {
  uint32_t c = 0xFFFFFFFFu;
  for (const char byte : bytes) {
    c ^= static_cast<unsigned char>(byte);
    for (int bit = 0; bit < 8; ++bit) c = (c & 1u) != 0 ? 0xEDB88320u ^ (c >> 1) : c >> 1;
  }
  return c ^ 0xFFFFFFFFu;
}

TEST(Crc32, AgreesWithTheDefinitionAtEveryLengthAndAlignment) {
  std::mt19937_64 rng(12);
  std::string bytes(300, '\0');
  for (char& b : bytes) b = static_cast<char>(rng() & 0xFFu);
  for (size_t start = 0; start < 8; ++start) {
    for (size_t length = 0; start + length <= bytes.size(); ++length) {
      const std::string_view piece(bytes.data() + start, length);
      ASSERT_EQ(crc32(piece), crc32_bitwise(piece)) << "start " << start << " length " << length;
    }
  }
}

TEST(Crc32, MatchesTheIeeeCheckValueAndChains) {
  EXPECT_EQ(crc32(std::string_view("123456789")), 0xCBF43926u);
  EXPECT_EQ(crc32(std::string_view()), 0u);
  EXPECT_EQ(crc32(std::string_view("56789"), crc32(std::string_view("1234"))), 0xCBF43926u);
  // why the CRC covers the length: a zeroed record header does not check out
  EXPECT_NE(crc32(std::string(4, '\0')), 0u);
}

TEST(Kinds, FourccReadsAsItsCharacters) {
  EXPECT_EQ(kind_name(kFootholdSamples), "'FTHD'");
  EXPECT_EQ(kind_name(kEpisodes), "'EPIS'");
  EXPECT_EQ(kind_name(0x00000102u), "0x00000102");
}

TEST_F(RecordFileTest, NewFileStartsWithTheDocumentedHeader) {
  const std::string path = file("header.rec");
  RecordWriter::open(path, kFootholdSamples).close();
  EXPECT_EQ(read_bytes(path), std::string("QNREC\r\n\x1a", 8) + le32(1) + "FTHD");
  const ReadResult r = read_records(path, kFootholdSamples, [](std::string_view, uint64_t) {
    ADD_FAILURE() << "an empty file has no records";
    return true;
  });
  EXPECT_EQ(r.records, 0u);
  EXPECT_EQ(r.intact_bytes, kFileHeaderBytes);
  EXPECT_TRUE(r.clean());
}

TEST_F(RecordFileTest, FiveHundredSamplesRoundTrip) {
  const std::string path = file("samples.rec");
  const auto samples = random_samples(500, 1);
  {
    auto writer = RecordWriter::open(path, kFootholdSamples);
    EXPECT_EQ(writer.recovered().records, 0u);
    for (const auto& s : samples) writer.append(s);
    EXPECT_EQ(writer.records(), 500u);
    EXPECT_EQ(writer.bytes(), size_of(path));
  }
  ReadResult r;
  const auto back = read_all<FootholdSample>(path, kFootholdSamples, &r);
  ASSERT_EQ(back.size(), samples.size());
  for (size_t i = 0; i < samples.size(); ++i) {
    ASSERT_TRUE(same(back[i], samples[i])) << "record " << i;
  }
  EXPECT_TRUE(r.clean()) << r.problem;
  EXPECT_EQ(r.records, 500u);
  EXPECT_EQ(r.intact_bytes, size_of(path));
  EXPECT_EQ(r.dropped_bytes, 0u);

  // reopening a clean file keeps everything and appends after it
  auto writer = RecordWriter::open(path, kFootholdSamples);
  EXPECT_EQ(writer.recovered().records, 500u);
  EXPECT_EQ(writer.recovered().dropped_bytes, 0u);
  std::mt19937_64 rng(2);
  writer.append(make_sample(rng, 500));
  writer.close();
  EXPECT_EQ(read_all<FootholdSample>(path, kFootholdSamples).size(), 501u);
}

TEST_F(RecordFileTest, CutAtEveryByteOfTheTailKeepsTheIntactPrefix) {
  const std::string source = file("source.rec");
  const auto samples = random_samples(8, 3);
  const std::vector<uint64_t> ends = write_file(source, samples);
  const std::string full = read_bytes(source);
  ASSERT_EQ(full.size(), ends.back());

  // every byte of the last two records, and a few cuts in the middle
  std::vector<uint64_t> cuts = {kFileHeaderBytes, kFileHeaderBytes + 3, ends[0] + 8, ends[1] + 4000,
                                ends[2] + 1};
  for (uint64_t cut = ends[5]; cut < full.size(); ++cut) cuts.push_back(cut);

  const auto extra = random_samples(2, 4);
  const std::string path = file("cut.rec");
  for (const uint64_t cut : cuts) {
    SCOPED_TRACE("cut at byte " + std::to_string(cut));
    write_bytes(path, full.substr(0, cut));
    size_t intact = 0;
    while (intact < ends.size() && ends[intact] <= cut) ++intact;
    const uint64_t boundary = intact == 0 ? kFileHeaderBytes : ends[intact - 1];

    ReadResult r;
    const auto back = read_all<FootholdSample>(path, kFootholdSamples, &r);
    ASSERT_EQ(back.size(), intact);
    for (size_t i = 0; i < intact; ++i) ASSERT_TRUE(same(back[i], samples[i])) << "record " << i;
    ASSERT_EQ(r.records, intact);
    ASSERT_EQ(r.intact_bytes, boundary);
    ASSERT_EQ(r.dropped_bytes, cut - boundary);
    if (cut == boundary) {
      ASSERT_TRUE(r.clean()) << r.problem;
    } else {
      const std::string where =
          "record " + std::to_string(intact) + " at byte " + std::to_string(boundary) + ": ";
      ASSERT_THAT(r.problem, StartsWith(where));
      ASSERT_THAT(r.problem,
                  HasSubstr(cut - boundary < kRecordHeaderBytes ? "truncated record header"
                                                                : "truncated payload"));
    }

    {
      auto writer = RecordWriter::open(path, kFootholdSamples, {.sync_every = 0});
      ASSERT_EQ(writer.recovered().records, intact);
      ASSERT_EQ(writer.recovered().dropped_bytes, cut - boundary);
      ASSERT_EQ(size_of(path), boundary);
      for (const auto& s : extra) writer.append(s);
      writer.close();
    }
    // what it cut off, it kept aside first: a length field damaged to run past the end reads
    // exactly like this torn tail
    const std::string aside = path + ".damaged.1";
    if (cut > boundary) {
      ASSERT_EQ(read_bytes(aside), full.substr(boundary, cut - boundary));
      ASSERT_EQ(::unlink(aside.c_str()), 0);
    } else {
      ASSERT_FALSE(std::filesystem::exists(aside));
    }
    const auto after = read_all<FootholdSample>(path, kFootholdSamples, &r);
    ASSERT_TRUE(r.clean()) << r.problem;
    ASSERT_EQ(after.size(), intact + extra.size());
    for (size_t i = 0; i < intact; ++i) ASSERT_TRUE(same(after[i], samples[i])) << "record " << i;
    for (size_t i = 0; i < extra.size(); ++i) ASSERT_TRUE(same(after[intact + i], extra[i]));
  }
}

TEST_F(RecordFileTest, FlippedByteStopsReadingBeforeItsRecord) {
  const std::string path = file("flipped.rec");
  const auto samples = random_samples(10, 5);
  const std::vector<uint64_t> ends = write_file(path, samples);
  std::string bytes = read_bytes(path);
  bytes[ends[3] + kRecordHeaderBytes + 50] ^= 0x10;  // inside record 4's payload
  write_bytes(path, bytes);

  ReadResult r;
  const auto back = read_all<FootholdSample>(path, kFootholdSamples, &r);
  ASSERT_EQ(back.size(), 4u);
  for (size_t i = 0; i < back.size(); ++i) EXPECT_TRUE(same(back[i], samples[i]));
  EXPECT_THAT(r.problem, StartsWith("record 4 at byte " + std::to_string(ends[3]) + ": "));
  EXPECT_THAT(r.problem, HasSubstr("CRC mismatch"));
  EXPECT_EQ(r.dropped_bytes, bytes.size() - ends[3]);

  // a length that changed but stays in range is caught by the CRC as well
  bytes = read_bytes(path);
  bytes[ends[3] + kRecordHeaderBytes + 50] ^= 0x10;
  bytes[ends[3]] ^= 0x01;
  write_bytes(path, bytes);
  EXPECT_THAT(
      read_records(path, kFootholdSamples, [](std::string_view, uint64_t) { return true; }).problem,
      StartsWith("record 4 at byte " + std::to_string(ends[3]) + ": "));

  // a writer cuts the damage off, keeping it aside first: the whole records behind the bad one
  // are in path.damaged.1, byte for byte, and the writer says where
  {
    auto writer = RecordWriter::open(path, kFootholdSamples);
    EXPECT_EQ(writer.recovered().records, 4u);
    EXPECT_THAT(writer.recovered().problem,
                HasSubstr("bytes cut off are kept in " + path + ".damaged.1"));
  }
  EXPECT_EQ(read_bytes(path + ".damaged.1"), bytes.substr(ends[3]));
  EXPECT_EQ(size_of(path), ends[3]);
}

TEST_F(RecordFileTest, ZeroFilledTailIsNotTakenForRecords) {
  const std::string path = file("zeros.rec");
  write_file(path, random_samples(3, 6));
  write_bytes(path, read_bytes(path) + std::string(64, '\0'));
  ReadResult r;
  EXPECT_EQ(read_all<FootholdSample>(path, kFootholdSamples, &r).size(), 3u);
  EXPECT_THAT(r.problem, HasSubstr("record 3 at byte"));
  EXPECT_THAT(r.problem, HasSubstr("CRC mismatch"));
  EXPECT_EQ(r.dropped_bytes, 64u);
}

TEST_F(RecordFileTest, HugeLengthFieldDoesNotAllocate) {
  const std::string path = file("huge.rec");
  const std::vector<uint64_t> ends = write_file(path, random_samples(5, 7));
  std::string bytes = read_bytes(path);
  bytes.replace(ends[1], 4, le32(0xFFFFFFF0u));  // record 2's length
  write_bytes(path, bytes);

  g_largest_allocation = 0;
  g_watch_allocations = true;
  uint64_t seen = 0;
  const ReadResult r = read_records(path, kFootholdSamples, [&](std::string_view, uint64_t) {
    ++seen;
    return true;
  });
  g_watch_allocations = false;
  EXPECT_EQ(seen, 2u);
  EXPECT_EQ(r.records, 2u);
  EXPECT_THAT(r.problem, HasSubstr("record 2 at byte " + std::to_string(ends[1])));
  EXPECT_THAT(r.problem, HasSubstr("record length 4294967280 exceeds"));
  EXPECT_LT(g_largest_allocation.load(), size_t{1} << 20) << "a reader allocated for the length";

  auto writer = RecordWriter::open(path, kFootholdSamples);
  EXPECT_EQ(writer.recovered().records, 2u);
  EXPECT_EQ(writer.bytes(), ends[1]);
}

TEST_F(RecordFileTest, UnparsablePayloadCountsAsCorrupt) {
  const std::string path = file("unparsable.rec");
  const std::vector<uint64_t> ends = write_file(path, random_samples(3, 8));
  // CRC-valid, but a varint that never ends is no protobuf message
  write_bytes(path, read_bytes(path) + frame(std::string(4, '\xff')));

  const ReadResult raw =
      read_records(path, kFootholdSamples, [](std::string_view, uint64_t) { return true; });
  EXPECT_EQ(raw.records, 4u);
  EXPECT_TRUE(raw.clean()) << raw.problem;

  ReadResult r;
  EXPECT_EQ(read_all<FootholdSample>(path, kFootholdSamples, &r).size(), 3u);
  EXPECT_EQ(r.problem, "record 3 at byte " + std::to_string(ends[2]) +
                           ": payload does not parse as quadnav.records.FootholdSample; skipped");
  EXPECT_EQ(r.records, 3u);
  // whole and CRC-valid: the file's intact part holds it, as a writer sees it
  EXPECT_EQ(r.intact_bytes, ends[2] + kRecordHeaderBytes + 4);
  EXPECT_EQ(r.dropped_bytes, 0u);
  EXPECT_FALSE(r.stopped);

  // a writer appends after it, and what it appends is read: the unparsable record hides nothing
  {
    auto writer = RecordWriter::open(path, kFootholdSamples);
    EXPECT_EQ(writer.recovered().records, 4u);
    writer.append(random_samples(1, 8).front());
    writer.close();
  }
  EXPECT_EQ(read_all<FootholdSample>(path, kFootholdSamples, &r).size(), 4u);
  EXPECT_EQ(r.problem, "record 3 at byte " + std::to_string(ends[2]) +
                           ": payload does not parse as quadnav.records.FootholdSample; skipped");
  write_bytes(path, read_bytes(path) + frame(std::string(4, '\xff')));
  EXPECT_EQ(read_all<FootholdSample>(path, kFootholdSamples, &r).size(), 4u);
  EXPECT_NE(r.problem.find("; skipped, with 1 more"), std::string::npos) << r.problem;
}

TEST_F(RecordFileTest, CallbackCanStopEarly) {
  const std::string path = file("stop.rec");
  const std::vector<uint64_t> ends = write_file(path, random_samples(5, 9));
  const ReadResult r =
      read_records(path, kFootholdSamples, [](std::string_view, uint64_t i) { return i < 2; });
  EXPECT_EQ(r.records, 3u);
  EXPECT_EQ(r.intact_bytes, ends[2]);
  EXPECT_TRUE(r.stopped);
  EXPECT_TRUE(r.clean());
}

TEST_F(RecordFileTest, WrongFilesAreRefusedNamingThePath) {
  auto expect_error = [](const auto& action, const std::string& path, const std::string& what) {
    try {
      action();
      ADD_FAILURE() << "no RecordError for " << path << " (" << what << ")";
    } catch (const RecordError& e) {
      EXPECT_THAT(e.what(), HasSubstr(path));
      EXPECT_THAT(e.what(), HasSubstr(what));
    }
  };
  auto read = [](const std::string& path, uint32_t kind) {
    return [path, kind] { read_all<FootholdSample>(path, kind); };
  };
  auto open_writer = [](const std::string& path, uint32_t kind) {
    return [path, kind] { RecordWriter::open(path, kind); };
  };

  const std::string missing = file("missing.rec");
  expect_error(read(missing, kFootholdSamples), missing, "not found");
  expect_error(open_writer(file("no/such/dir/x.rec"), kFootholdSamples), file("no/such/dir/x.rec"),
               "cannot create");

  const std::string episodes = file("episodes.rec");
  {
    auto writer = RecordWriter::open(episodes, kEpisodes);
    EpisodeRecord e;
    e.set_episode(1);
    e.set_outcome("success");
    writer.append(e);
  }
  expect_error(read(episodes, kFootholdSamples), episodes, "holds 'EPIS' records, not 'FTHD'");
  expect_error(open_writer(episodes, kFootholdSamples), episodes,
               "holds 'EPIS' records, not 'FTHD'");
  EXPECT_EQ(read_all<EpisodeRecord>(episodes, kEpisodes).size(), 1u);

  const std::string text = file("text.rec");
  write_bytes(text, "not a record file, just some text\n");
  expect_error(read(text, kFootholdSamples), text, "not a quadnav record file");
  expect_error(open_writer(text, kFootholdSamples), text, "not a quadnav record file");
  EXPECT_EQ(read_bytes(text), "not a record file, just some text\n") << "the writer changed it";

  const std::string future = file("future.rec");
  write_file(future, {});
  std::string bytes = read_bytes(future);
  bytes.replace(8, 4, le32(2));
  write_bytes(future, bytes);
  expect_error(read(future, kFootholdSamples), future, "format version 2");
  expect_error(open_writer(future, kFootholdSamples), future, "format version 2");

  const std::string short_file = file("short.rec");
  write_bytes(short_file, "QNREC");
  expect_error(read(short_file, kFootholdSamples), short_file, "too short");
  expect_error(open_writer(short_file, kFootholdSamples), short_file, "too short");

  expect_error(read(dir_.path().string(), kFootholdSamples), dir_.path().string(),
               "not a regular file");
}

TEST_F(RecordFileTest, SecondWriterIsRefusedWhileTheFirstIsOpen) {
  const std::string path = file("locked.rec");
  auto first = RecordWriter::open(path, kFootholdSamples);
  try {
    RecordWriter::open(path, kFootholdSamples);
    ADD_FAILURE() << "a second writer opened the file";
  } catch (const RecordError& e) {
    EXPECT_THAT(e.what(), HasSubstr(path + ": another RecordWriter has it open"));
  }
  first.close();
  EXPECT_NO_THROW(RecordWriter::open(path, kFootholdSamples));
}

TEST_F(RecordFileTest, OversizedMessageIsRefusedAndLeavesTheFileAlone) {
  const std::string path = file("oversized.rec");
  auto writer = RecordWriter::open(path, kFootholdSamples);
  FootholdSample big;
  big.set_gray(std::string(kMaxRecordBytes + 1, 'x'));
  try {
    writer.append(big);
    ADD_FAILURE() << "an oversized record was written";
  } catch (const RecordError& e) {
    EXPECT_THAT(e.what(), HasSubstr("records are limited to 16777216 bytes"));
  }
  EXPECT_EQ(size_of(path), kFileHeaderBytes);
  std::mt19937_64 rng(10);
  writer.append(make_sample(rng, 0));
  EXPECT_EQ(writer.records(), 1u);
}

TEST_F(RecordFileTest, MovedAndClosedWritersRefuseAppends) {
  const std::string path = file("moved.rec");
  std::mt19937_64 rng(11);
  const FootholdSample s = make_sample(rng, 0);
  auto a = RecordWriter::open(path, kFootholdSamples, {.sync_every = 0});
  a.append(s);
  RecordWriter b = std::move(a);
  EXPECT_FALSE(a.is_open());  // a moved-from writer is closed
  EXPECT_THROW(a.append(s), RecordError);
  b.append(s);
  b.sync();
  EXPECT_EQ(b.records(), 2u);
  b.close();
  b.close();  // closing twice is harmless
  try {
    b.append(s);
    ADD_FAILURE() << "a closed writer appended";
  } catch (const RecordError& e) {
    EXPECT_THAT(e.what(), HasSubstr(path + ": cannot append: the writer is closed"));
  }
  EXPECT_EQ(read_all<FootholdSample>(path, kFootholdSamples).size(), 2u);
}

TEST_F(RecordFileTest, LengthDamagedPastTheEndKeepsTheRecordsBehindItAside) {
  const std::string path = file("long_length.rec");
  const auto samples = random_samples(10, 5);
  const std::vector<uint64_t> ends = write_file(path, samples);
  std::string bytes = read_bytes(path);
  // record 4's length now runs past the end of the file: it reads as a tail cut short
  const uint32_t length = 1u << 20;
  for (int i = 0; i < 4; ++i) bytes[ends[3] + i] = static_cast<char>((length >> (8 * i)) & 0xFFu);
  write_bytes(path, bytes);
  ReadResult r;
  ASSERT_EQ(read_all<FootholdSample>(path, kFootholdSamples, &r).size(), 4u);
  EXPECT_THAT(r.problem, HasSubstr("truncated payload"));

  // records 5 to 9 are whole behind it: the writer that cuts them off keeps them
  {
    auto writer = RecordWriter::open(path, kFootholdSamples);
    EXPECT_EQ(writer.recovered().records, 4u);
    EXPECT_THAT(writer.recovered().problem,
                HasSubstr("bytes cut off are kept in " + path + ".damaged.1"));
  }
  EXPECT_EQ(read_bytes(path + ".damaged.1"), bytes.substr(ends[3]));
  EXPECT_EQ(size_of(path), ends[3]);
}

TEST_F(RecordFileTest, WriterKilledMidAppendLeavesOnlyIntactRecords) {
  const std::string path = file("killed.rec");
  constexpr uint64_t kRecordsPerRound = 40;
  constexpr int kRounds = 4;
  uint64_t kept = 0;
  int torn_tails = 0;
  for (int round = 0; round < kRounds; ++round) {
    SCOPED_TRACE("round " + std::to_string(round));
    // even rounds sync every 64 KiB record; odd ones write 256 KiB records without syncing, so
    // the kill is likelier to land inside a write that spans many pages
    const bool big = round % 2 == 1;
    const uint32_t side = big ? 512 : 256;
    const WriterOptions options{.sync_every = big ? 0u : 1u};
    const uint64_t start_bytes = size_of(path);
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      // the child appends numbered samples until it is killed
      try {
        auto writer = RecordWriter::open(path, kFootholdSamples, options);
        std::mt19937_64 rng(static_cast<uint64_t>(round));
        FootholdSample s = make_sample(rng, 0, side);
        for (uint64_t step = writer.records();; ++step) {
          s.set_step(step);
          writer.append(s);
        }
      } catch (const std::exception& e) {
        std::cerr << "writer child: " << e.what() << "\n";
      }
      ::_exit(3);
    }
    const bool grew = quadnav::testing::wait_until(
        [&] { return size_of(path) >= start_bytes + kRecordsPerRound * side * side; },
        std::chrono::seconds(30));
    ::kill(pid, SIGKILL);
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, 0), pid);
    ASSERT_TRUE(grew) << "the writer did not get going";
    ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL)
        << "the writer ended by itself, status " << status;

    ReadResult before;
    const auto samples = read_all<FootholdSample>(path, kFootholdSamples, &before);
    if (!before.clean()) ++torn_tails;
    ASSERT_GE(samples.size(), kept + kRecordsPerRound - 1);
    for (size_t i = 0; i < samples.size(); ++i) ASSERT_EQ(samples[i].step(), i);

    {
      auto writer = RecordWriter::open(path, kFootholdSamples);
      ASSERT_EQ(writer.recovered().records, samples.size());
      ASSERT_EQ(writer.recovered().dropped_bytes, before.dropped_bytes);
      ASSERT_EQ(writer.bytes(), before.intact_bytes);
    }
    ReadResult after;
    ASSERT_EQ(read_all<FootholdSample>(path, kFootholdSamples, &after).size(), samples.size());
    ASSERT_TRUE(after.clean()) << after.problem;
    kept = samples.size();
  }
  std::cout << "killed writer: " << kept << " records kept over " << kRounds << " rounds, "
            << torn_tails << " torn tails cut off\n";
}

}  // namespace
}  // namespace quadnav::records
