// FramePreparer's errors: an unreadable frame fails as bad input naming the feature folder, a frame
// over the memory budget as the budget's error (the stage fails, exit 1), whichever stage prepares.
#include "pipeline/correspondence/frame_preparer.h"

#include <gtest/gtest.h>

#include <stdexcept>

#include "pipeline/core/error.h"
#include "pipeline/core/memory_budget.h"

namespace recon {
namespace {

struct TwoFrames {
  FrameIndex index;
  std::vector<const FrameEntry*> frames;
  std::vector<FramePair> pairs = {{0, 1}};
  FilterChainOptions chain;
  TwoFrames() {
    index.frames.resize(2);
    index.frames[1].id = 1;
    frames = {&index.frames[0], &index.frames[1]};
  }
};

TEST(FramePreparer, AnUnreadableFrameIsBadInputNamingTheFeatureFolder) {
  TwoFrames t;
  FramePreparer p(t.frames, t.pairs, t.index, "frames", "feat_dir", t.chain, [](frame_id_t id) -> FeatureSet {
    throw std::runtime_error("frame " + std::to_string(id) + " torn");
  });
  EXPECT_EQ(p.Prepare(p.SlotOf(1)), nullptr);
  try {
    p.ThrowFirstError();
    FAIL() << "no error";
  } catch (const MemoryBudgetError&) {
    FAIL() << "an unreadable frame is not a budget error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("feat_dir"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("frame 1 torn"), std::string::npos) << e.what();
  }
}

TEST(FramePreparer, AFrameOverTheMemoryBudgetKeepsItsBudgetError) {
  TwoFrames t;
  FramePreparer p(t.frames, t.pairs, t.index, "frames", "feat_dir", t.chain,
                  [](frame_id_t) -> FeatureSet { throw MemoryBudgetError("memory budget exceeded: features"); });
  EXPECT_EQ(p.Prepare(p.SlotOf(0)), nullptr);
  try {
    p.ThrowFirstError();
    FAIL() << "no error";
  } catch (const MemoryBudgetError& e) {
    EXPECT_EQ(std::string(e.what()), "memory budget exceeded: features");
  } catch (const std::exception& e) {
    FAIL() << "a budget error became another error: " << e.what();
  }
}

}  // namespace
}  // namespace recon
