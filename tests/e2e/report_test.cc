// The report of a job (pipeline/eval/report.h): `recon run` writes it at the end and `recon report`
// rewrites it; headless Chromium opens the job and session pages, every <img> must load from a
// file beside the page (and decode with OpenCV), and every number in a table must be the one of
// the page's metrics.json. A job stopped early reports the missing figures as null.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <regex>

#include "pipeline/eval/metrics_json.h"
#include "pipeline/io/file_util.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

using nlohmann::json;

// The page's DOM after load, with one "IMG <src> <naturalWidth> <naturalHeight>" line per image
// written into it by a script appended to a copy of the page (the page itself has none of it).
std::string DumpDomWithImageCheck(const testing::TempDir& d, const std::string& page) {
  std::string html = testing::ReadText(page);
  const std::string probe =
      "<pre id=\"imgcheck\"></pre><script>window.addEventListener('load', function() {"
      "var out = ''; document.querySelectorAll('img').forEach(function(i) {"
      "out += 'IMG ' + i.getAttribute('src') + ' ' + i.naturalWidth + ' ' + i.naturalHeight + '\\n'; });"
      "document.getElementById('imgcheck').textContent = out + 'DONE'; });</script>";
  const size_t end = html.rfind("</body>");
  EXPECT_NE(end, std::string::npos) << page;
  html.insert(end, probe);
  const std::string check = JoinPath(ParentDir(page), "index_check.html");
  testing::WriteText(check, html);
  std::string out;
  const std::string cmd =
      "chromium --headless --no-sandbox --disable-gpu --allow-file-access-from-files "
      "--virtual-time-budget=5000 --user-data-dir=" +
      d.path() + "/chromium-profile --dump-dom file://" + check + " 2>/dev/null";
  EXPECT_EQ(testing::RunCommand(cmd, &out), 0) << out;
  return out;
}

// Every image loaded in the browser and is a file beside the page that OpenCV decodes to the same size.
int CheckImages(const std::string& dom, const std::string& page_dir) {
  EXPECT_NE(dom.find("DONE"), std::string::npos) << "the load handler did not run:\n" << dom.substr(0, 2000);
  const std::regex img_line("IMG (\\S+) (\\d+) (\\d+)");
  int n = 0;
  for (auto it = std::sregex_iterator(dom.begin(), dom.end(), img_line); it != std::sregex_iterator(); ++it, ++n) {
    const std::string src = (*it)[1];
    const int w = std::stoi((*it)[2]), h = std::stoi((*it)[3]);
    EXPECT_EQ(src.find('/'), std::string::npos) << src << ": images must lie beside the page";
    EXPECT_GT(w, 0) << src << " did not load in Chromium";
    const cv::Mat img = cv::imread(JoinPath(page_dir, src), cv::IMREAD_UNCHANGED);
    EXPECT_FALSE(img.empty()) << src;
    if (img.empty()) continue;
    EXPECT_EQ(img.cols, w) << src;
    EXPECT_EQ(img.rows, h) << src;
  }
  return n;
}

// Every table cell that names a metric shows that metric of metrics.json (value x scale, rounded
// to its decimals), or a dash when it is null. Returns the number of cells with a number.
int CheckTableNumbers(const std::string& dom, const json& metrics) {
  const std::regex cell(
      "<td[^>]*data-key=\"([^\"]+)\"[^>]*data-scale=\"([^\"]+)\"[^>]*data-decimals=\"(\\d+)\"[^>]*>([^<]*)</td>");
  int numbers = 0, cells = 0;
  for (auto it = std::sregex_iterator(dom.begin(), dom.end(), cell); it != std::sregex_iterator(); ++it, ++cells) {
    const std::string key = (*it)[1], text = (*it)[4];
    const double scale = std::stod((*it)[2]);
    const int decimals = std::stoi((*it)[3]);
    const json v = MetricAt(metrics, key);
    if (v.is_null()) {
      EXPECT_EQ(text, "\xe2\x80\x93") << key << " is null in metrics.json, the page shows '" << text << "'";
      continue;
    }
    EXPECT_TRUE(v.is_number()) << key;
    if (!v.is_number()) continue;
    ++numbers;
    char* end = nullptr;
    const double shown = std::strtod(text.c_str(), &end);
    EXPECT_NE(end, text.c_str()) << key << ": '" << text << "' is not a number";
    if (end == text.c_str()) continue;
    EXPECT_NEAR(shown, v.get<double>() * scale, 0.5 * std::pow(10.0, -decimals) + 1e-9) << key;
  }
  EXPECT_GT(cells, 10);
  return numbers;
}

json ReadJson(const std::string& path) { return json::parse(testing::ReadText(path)); }

TEST(Report, PagesLoadInChromiumAndShowTheNumbersOfMetricsJson) {
  testing::TempDir d;
  const std::string job = testing::WriteSyntheticJob(d, "{preset: middle, trajectory: trail, num_frames: 8}");
  std::string out;
  ASSERT_EQ(testing::RunRecon("run " + job + " --quiet", &out), 0) << out;
  const std::string ws = d.path() + "/ws";
  ASSERT_TRUE(FileExists(ws + "/report/index.html")) << "recon run writes the report at the end\n" << out;
  ASSERT_EQ(testing::RunRecon("report " + job, &out), 0) << out;
  EXPECT_NE(out.find("report/index.html"), std::string::npos) << out;

  const json job_metrics = ReadJson(ws + "/report/metrics.json");
  ASSERT_EQ(job_metrics["sessions"].size(), 1u);
  const json& s = job_metrics["sessions"][0];
  EXPECT_EQ(s["status"], "complete");
  EXPECT_EQ(s["frames"]["extracted"], 8);
  EXPECT_TRUE(s["trajectory"]["final"]["ate_rmse_m"].is_number()) << "the synthetic session has ground truth";
  const json session_metrics = ReadJson(ws + "/s/report/metrics.json");
  EXPECT_EQ(session_metrics["trajectory"], s["trajectory"]);
  EXPECT_TRUE(session_metrics["top_view"]["up_axis"].is_string());
  // align_pairs' sensor estimate, in metrics.json and on the page (the numbers checked below).
  for (const char* k : {"colour_readout_s", "depth_readout_s", "depth_sigma_coeff_per_m"})
    EXPECT_TRUE(session_metrics["sensor"][k]["value"].is_number()) << k << "\n" << session_metrics["sensor"];
  const std::string session_html = testing::ReadText(ws + "/s/report/index.html");
  EXPECT_NE(session_html.find("data-key=\"/sensor/depth_sigma_coeff_per_m/value\""), std::string::npos);
  // The top view says which plane it shows (horizontal-vertical axis, not mirrored) and from where.
  const std::string up = session_metrics["top_view"]["up_axis"];
  const std::map<std::string, std::string> plane_of = {{"+z", "x-y"}, {"-z", "y-x"}, {"+y", "z-x"},
                                                       {"-y", "x-z"}, {"+x", "y-z"}, {"-x", "z-y"}};
  ASSERT_TRUE(plane_of.count(up)) << up;
  const std::string plane = plane_of.at(up);
  EXPECT_NE(session_html.find("in the " + plane + " plane, seen from " + up + ", the up axis"), std::string::npos)
      << up << "\n"
      << session_html;

  std::string which;
  if (testing::RunCommand("command -v chromium", &which) != 0) {
    std::printf("SKIPPED: chromium not installed (scripts/install-deps installs it); browser check not run\n");
    GTEST_SKIP() << "chromium not installed";
  }
  const std::string job_dom = DumpDomWithImageCheck(d, ws + "/report/index.html");
  CheckImages(job_dom, ws + "/report");
  EXPECT_GT(CheckTableNumbers(job_dom, job_metrics), 8);
  const std::string session_dom = DumpDomWithImageCheck(d, ws + "/s/report/index.html");
  EXPECT_GE(CheckImages(session_dom, ws + "/s/report"), 5)
      << "trajectory, error, correspondence pictures and map previews";
  EXPECT_GT(CheckTableNumbers(session_dom, session_metrics), 20);
}

TEST(Report, AJobStoppedEarlyHasNullFiguresNotZeros) {
  testing::TempDir d;
  const std::string job = testing::WriteSyntheticJob(d, "{preset: middle, trajectory: trail, num_frames: 5}");
  std::string out;
  ASSERT_EQ(testing::RunRecon("run " + job + " --until align_pairs --quiet", &out), 0) << out;
  const json m = ReadJson(d.path() + "/ws/s/report/metrics.json");
  EXPECT_EQ(m["status"], "partial");
  EXPECT_EQ(m["first_incomplete_stage"], "refine_bundle");
  EXPECT_TRUE(m["trajectory"]["odometry"]["ate_rmse_m"].is_number());
  EXPECT_TRUE(m["trajectory"]["final"].is_null());
  EXPECT_TRUE(m["loops"]["accepted"].is_null());
  EXPECT_TRUE(m["map"]["points"].is_null());
  EXPECT_TRUE(m["sensor"]["depth_sigma_coeff_per_m"]["value"].is_number()) << "align_pairs ran";
  // 5 frames at 30 Hz span 0.13 s: no pose pair 1 s apart, so no RPE over 1 s.
  EXPECT_TRUE(m["trajectory"]["odometry"]["rpe_s_trans_rmse_m"].is_null());
  EXPECT_TRUE(m["trajectory"]["odometry"]["rpe_frames_trans_rmse_m"].is_number());
  const std::string html = testing::ReadText(d.path() + "/ws/s/report/index.html");
  EXPECT_NE(html.find("first stage without a manifest: refine_bundle"), std::string::npos);
}

}  // namespace
}  // namespace recon
