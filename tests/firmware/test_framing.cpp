// CRC-16/CCITT-FALSE, COBS and the frame assembler: what a third-party client relies on.
#include <gtest/gtest.h>

#include <cstring>
#include <vector>

#include "board_fakes.hpp"
#include "rig/cobs.hpp"
#include "rig/crc16.hpp"
#include "rig/framing.hpp"

namespace {

using rig::FrameAssembler;
using rig::FrameStatus;

std::vector<FrameStatus> feed(FrameAssembler& assembler, const std::vector<uint8_t>& bytes) {
  std::vector<FrameStatus> statuses;
  for (uint8_t b : bytes) {
    const FrameStatus s = assembler.push(b);
    if (s != FrameStatus::kNone) statuses.push_back(s);
  }
  return statuses;
}

std::vector<uint8_t> cobs_round_trip(const std::vector<uint8_t>& data) {
  std::vector<uint8_t> encoded(rig::cobs_max_encoded(data.size()));
  const size_t n = rig::cobs_encode(data.data(), data.size(), encoded.data(), encoded.size());
  EXPECT_GT(n, 0u);
  encoded.resize(n);
  for (uint8_t b : encoded) EXPECT_NE(b, 0) << "COBS output must contain no zero";
  std::vector<uint8_t> decoded(data.size() + 1);
  size_t length = 0;
  EXPECT_TRUE(rig::cobs_decode(encoded.data(), encoded.size(), decoded.data(), decoded.size(), &length));
  decoded.resize(length);
  return decoded;
}

TEST(Crc16, CheckValueOf123456789) {
  const char* check = "123456789";
  EXPECT_EQ(rig::crc16_ccitt_false(reinterpret_cast<const uint8_t*>(check), 9), 0x29B1);
}

TEST(Crc16, EmptyInputIsInit) { EXPECT_EQ(rig::crc16_ccitt_false(nullptr, 0), 0xFFFF); }

TEST(Cobs, RoundTripsZerosAndLongRuns) {
  const std::vector<std::vector<uint8_t>> cases = {
      {}, {0}, {0, 0}, {1, 0, 2}, {0x11, 0x22, 0x00, 0x33}, std::vector<uint8_t>(253, 7),
      std::vector<uint8_t>(254, 7), std::vector<uint8_t>(255, 7), std::vector<uint8_t>(600, 0)};
  for (const auto& data : cases) EXPECT_EQ(cobs_round_trip(data), data) << "size " << data.size();
  std::vector<uint8_t> ramp(386);
  for (size_t i = 0; i < ramp.size(); ++i) ramp[i] = static_cast<uint8_t>(i);
  EXPECT_EQ(cobs_round_trip(ramp), ramp);
}

TEST(Cobs, KnownEncoding) {
  const uint8_t data[] = {0x11, 0x22, 0x00, 0x33};
  uint8_t out[8];
  ASSERT_EQ(rig::cobs_encode(data, 4, out, sizeof out), 5u);
  const uint8_t expected[] = {0x03, 0x11, 0x22, 0x02, 0x33};
  EXPECT_EQ(0, std::memcmp(out, expected, 5));
}

TEST(Cobs, RejectsACodeThatPointsPastTheEnd) {
  const uint8_t truncated[] = {0x05, 0x11, 0x22};  // promises 4 bytes, has 2
  uint8_t out[8];
  size_t length = 0;
  EXPECT_FALSE(rig::cobs_decode(truncated, 3, out, sizeof out, &length));
}

TEST(Cobs, EncodeRefusesTooSmallOutput) {
  const uint8_t data[4] = {1, 2, 3, 4};
  uint8_t out[4];
  EXPECT_EQ(rig::cobs_encode(data, 4, out, sizeof out), 0u);
}

// The worked example of proto/README.md: Request{seq: 1, get_info: {}}.
TEST(Framing, WorkedExampleFromTheProtocolDocument) {
  const std::vector<uint8_t> payload = {0x08, 0x01, 0x52, 0x00};
  const std::vector<uint8_t> expected = {0x04, 0x08, 0x01, 0x52, 0x03, 0xEE, 0x5E, 0x00};
  EXPECT_EQ(rig_test::frame(payload), expected);
  rig_Request request = rig_Request_init_zero;
  request.seq = 1;
  request.which_body = rig_Request_get_info_tag;
  EXPECT_EQ(rig_test::encode_request(request), payload);
}

TEST(Framing, AssemblesAValidFrame) {
  FrameAssembler assembler;
  const std::vector<uint8_t> payload = {0x08, 0x00, 0x00, 0x07};
  EXPECT_EQ(feed(assembler, rig_test::frame(payload)), std::vector<FrameStatus>{FrameStatus::kPayload});
  EXPECT_EQ(std::vector<uint8_t>(assembler.payload(), assembler.payload() + assembler.payload_length()),
            payload);
}

TEST(Framing, EmptyPayloadIsAValidFrame) {
  FrameAssembler assembler;
  EXPECT_EQ(feed(assembler, rig_test::frame({})), std::vector<FrameStatus>{FrameStatus::kPayload});
  EXPECT_EQ(assembler.payload_length(), 0u);
}

TEST(Framing, RepeatedDelimitersAreIgnored) {
  FrameAssembler assembler;
  EXPECT_TRUE(feed(assembler, {0, 0, 0}).empty());
}

TEST(Framing, CrcMismatchIsReported) {
  FrameAssembler assembler;
  std::vector<uint8_t> wire = rig_test::frame({0x08, 0x05});
  wire[1] ^= 0x01;  // flip one payload bit
  EXPECT_EQ(feed(assembler, wire), std::vector<FrameStatus>{FrameStatus::kCrcMismatch});
}

TEST(Framing, TruncatedFrameIsReportedAndTheNextFrameStillArrives) {
  FrameAssembler assembler;
  std::vector<uint8_t> good = rig_test::frame({0x08, 0x05, 0x52, 0x00});
  std::vector<uint8_t> truncated(good.begin(), good.begin() + 3);  // COBS code promises more
  truncated.push_back(0);
  std::vector<uint8_t> stream = truncated;
  stream.insert(stream.end(), good.begin(), good.end());
  EXPECT_EQ(feed(assembler, stream),
            (std::vector<FrameStatus>{FrameStatus::kBadEncoding, FrameStatus::kPayload}));
}

TEST(Framing, FrameShorterThanTheCrcIsBadEncoding) {
  FrameAssembler assembler;
  EXPECT_EQ(feed(assembler, {0x02, 0x41, 0x00}), std::vector<FrameStatus>{FrameStatus::kBadEncoding});
}

TEST(Framing, GarbageBetweenFramesIsOneErrorAndDoesNotCorruptNeighbours) {
  FrameAssembler assembler;
  const std::vector<uint8_t> a = rig_test::frame({0x08, 0x01});
  const std::vector<uint8_t> b = rig_test::frame({0x08, 0x02});
  std::vector<uint8_t> stream = a;
  for (uint8_t g : {0x13, 0x37, 0xC0, 0xFF, 0x01}) stream.push_back(g);
  stream.push_back(0);
  stream.insert(stream.end(), b.begin(), b.end());
  std::vector<FrameStatus> statuses;
  std::vector<std::vector<uint8_t>> payloads;
  for (uint8_t byte : stream) {
    const FrameStatus s = assembler.push(byte);
    if (s == FrameStatus::kNone) continue;
    statuses.push_back(s);
    if (s == FrameStatus::kPayload) {
      payloads.emplace_back(assembler.payload(), assembler.payload() + assembler.payload_length());
    }
  }
  ASSERT_EQ(statuses.size(), 3u);
  EXPECT_EQ(statuses[0], FrameStatus::kPayload);
  EXPECT_NE(statuses[1], FrameStatus::kPayload);
  EXPECT_EQ(statuses[2], FrameStatus::kPayload);
  EXPECT_EQ(payloads[0], (std::vector<uint8_t>{0x08, 0x01}));
  EXPECT_EQ(payloads[1], (std::vector<uint8_t>{0x08, 0x02}));
}

TEST(Framing, OversizedFrameIsReportedOnceThenResynchronises) {
  FrameAssembler assembler;
  std::vector<uint8_t> stream(rig::kMaxEncodedFrame + 50, 0x01);
  stream.push_back(0);
  const std::vector<uint8_t> good = rig_test::frame({0x08, 0x09});
  stream.insert(stream.end(), good.begin(), good.end());
  EXPECT_EQ(feed(assembler, stream),
            (std::vector<FrameStatus>{FrameStatus::kOversize, FrameStatus::kPayload}));
}

TEST(Framing, LargestPayloadFitsAndOneMoreDoesNot) {
  std::vector<uint8_t> largest(rig::kMaxPayload, 0xAB);
  const std::vector<uint8_t> wire = rig_test::frame(largest);
  ASSERT_FALSE(wire.empty());
  EXPECT_LE(wire.size(), rig::kMaxFrameOnWire);
  FrameAssembler assembler;
  EXPECT_EQ(feed(assembler, wire), std::vector<FrameStatus>{FrameStatus::kPayload});
  EXPECT_EQ(assembler.payload_length(), rig::kMaxPayload);

  std::vector<uint8_t> too_long(rig::kMaxPayload + 1, 0xAB);
  uint8_t out[rig::kMaxFrameOnWire + 8];
  EXPECT_EQ(rig::encode_frame(too_long.data(), too_long.size(), out, sizeof out), 0u);
}

}  // namespace
