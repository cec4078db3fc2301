// PLY writer/reader: round trips, header layout, atomic replacement, rejection of corrupt files.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "pipeline/core/error.h"
#include "pipeline/io/ply.h"

namespace recon {
namespace {

namespace fs = std::filesystem;

class PlyTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("io_ply_test_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

PointCloud RandomCloud(size_t n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(-5.0f, 5.0f);
  std::uniform_int_distribution<int> c(0, 255);
  PointCloud cloud;
  for (size_t i = 0; i < n; ++i) {
    cloud.points.emplace_back(u(rng), u(rng), u(rng));
    cloud.normals.push_back(Eigen::Vector3f(u(rng), u(rng), u(rng)).normalized());
    cloud.colors_rgb.push_back(
        {static_cast<uint8_t>(c(rng)), static_cast<uint8_t>(c(rng)), static_cast<uint8_t>(c(rng))});
  }
  return cloud;
}

std::string ReadAll(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}
void WriteAll(const std::string& path, const std::string& data) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(data.data(), static_cast<std::streamsize>(data.size()));
}

TEST_F(PlyTest, CloudRoundTripIsExact) {
  const PointCloud a = RandomCloud(1000, 1);
  const std::string path = Path("cloud.ply");
  WritePly(path, a, "test cloud");
  const PointCloud b = ReadPlyPointCloud(path);
  ASSERT_EQ(b.size(), a.size());
  EXPECT_EQ(b.points, a.points);
  EXPECT_EQ(b.normals, a.normals);
  EXPECT_EQ(b.colors_rgb, a.colors_rgb);
  // Header as documented; binary size exact (27 bytes per vertex).
  const std::string data = ReadAll(path);
  const size_t end = data.find("end_header\n");
  ASSERT_NE(end, std::string::npos);
  const std::string header = data.substr(0, end);
  EXPECT_EQ(header.rfind("ply\nformat binary_little_endian 1.0\n", 0), 0u);
  EXPECT_NE(header.find("element vertex 1000\n"), std::string::npos);
  EXPECT_NE(header.find("property float nx\n"), std::string::npos);
  EXPECT_NE(header.find("property uchar red\nproperty uchar green\nproperty uchar blue\n"), std::string::npos);
  EXPECT_NE(header.find("comment test cloud\n"), std::string::npos);
  EXPECT_EQ(header.find("element face"), std::string::npos);
  EXPECT_EQ(data.size() - end - 11, 1000u * 27u);
  // No temporary file left behind.
  size_t files = 0;
  for (const auto& e : fs::directory_iterator(dir_)) {
    ++files;
    EXPECT_EQ(e.path().filename(), "cloud.ply");
  }
  EXPECT_EQ(files, 1u);
}

TEST_F(PlyTest, CloudWithoutNormalsOrColours) {
  PointCloud a = RandomCloud(10, 2);
  a.normals.clear();
  a.colors_rgb.clear();
  const std::string path = Path("xyz.ply");
  WritePly(path, a);
  const PointCloud b = ReadPlyPointCloud(path);
  EXPECT_EQ(b.points, a.points);
  EXPECT_TRUE(b.normals.empty());
  EXPECT_TRUE(b.colors_rgb.empty());
  EXPECT_EQ(ReadPlyMesh(path).triangles.size(), 0u);
}

TEST_F(PlyTest, MeshRoundTripIsExact) {
  TriangleMesh m;
  const PointCloud c = RandomCloud(50, 3);
  m.vertices = c.points;
  m.normals = c.normals;
  m.colors_rgb = c.colors_rgb;
  for (int i = 0; i + 2 < 50; ++i) m.triangles.push_back({i, i + 1, i + 2});
  const std::string path = Path("mesh.ply");
  WritePly(path, m);
  const TriangleMesh r = ReadPlyMesh(path);
  EXPECT_EQ(r.vertices, m.vertices);
  EXPECT_EQ(r.normals, m.normals);
  EXPECT_EQ(r.colors_rgb, m.colors_rgb);
  EXPECT_EQ(r.triangles, m.triangles);
  const std::string data = ReadAll(path);
  EXPECT_NE(data.find("element face 48\nproperty list uchar int vertex_indices\n"), std::string::npos);
  // The mesh's vertices also read as a cloud.
  EXPECT_EQ(ReadPlyPointCloud(path).points, m.vertices);
}

TEST_F(PlyTest, OverwriteReplacesTheFileWhole) {
  const std::string path = Path("map.ply");
  WritePly(path, RandomCloud(500, 4));
  const PointCloud small = RandomCloud(3, 5);
  WritePly(path, small);
  EXPECT_EQ(ReadPlyPointCloud(path).points, small.points);
}

TEST_F(PlyTest, TruncatedFileIsRejectedWithItsName) {
  const std::string path = Path("truncated.ply");
  WritePly(path, RandomCloud(100, 6));
  const std::string data = ReadAll(path);
  WriteAll(path, data.substr(0, data.size() - 10));
  try {
    ReadPlyPointCloud(path);
    FAIL() << "truncated file accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.path(), path);
    EXPECT_NE(std::string(e.what()).find("truncated.ply"), std::string::npos) << e.what();
    EXPECT_NE(e.reason().find("truncated"), std::string::npos) << e.reason();
  }
  // Cut inside the header.
  WriteAll(path, data.substr(0, 40));
  EXPECT_THROW(ReadPlyPointCloud(path), InputError);
}

TEST_F(PlyTest, CorruptFilesAreRejected) {
  TriangleMesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  m.triangles = {{0, 1, 2}};
  const std::string path = Path("bad.ply");
  WritePly(path, m);
  const std::string good = ReadAll(path);
  auto expect_reject = [&](const std::string& data, const std::string& what) {
    WriteAll(path, data);
    try {
      ReadPlyMesh(path);
      ADD_FAILURE() << what << " accepted";
    } catch (const InputError& e) {
      EXPECT_EQ(e.path(), path) << what;
    }
  };
  std::string s = good;
  s[0] = 'x';
  expect_reject(s, "bad magic");
  s = good;
  s.replace(s.find("binary_little_endian"), 20, "binary_big_endian___");
  expect_reject(s, "big endian");
  s = good;
  s.replace(s.find("float x"), 7, "double x");
  expect_reject(s, "double coordinates");
  s = good + "junk";
  expect_reject(s, "trailing bytes");
  // Face index out of range: last int32 of the file.
  s = good;
  const int32_t bad_index = 7;
  std::memcpy(&s[s.size() - 4], &bad_index, 4);
  expect_reject(s, "vertex index out of range");
  // A quad face.
  s = good;
  s[s.size() - 13] = 4;
  expect_reject(s, "non-triangle face");
  EXPECT_THROW(ReadPlyPointCloud(Path("missing.ply")), InputError);
}

TEST_F(PlyTest, UnwritableDestinationThrows) {
  // A failed write is not bad input: OutputError, exit 1.
  EXPECT_THROW(WritePly(Path("no/such/dir/map.ply"), RandomCloud(3, 7)), OutputError);
}

// A minimal reader of binary PCD v0.7 as PCL reads it: header keys, then POINTS records of the
// FIELDS with their SIZE / TYPE; rgb a uint32 0x00RRGGBB.
PointCloud ReadPcdLikePcl(const std::string& path) {
  const std::string data = ReadAll(path);
  std::istringstream in(data);
  std::vector<std::string> fields, sizes, types;
  size_t points = 0, width = 0, height = 0;
  std::string line;
  size_t offset = 0;
  while (std::getline(in, line)) {
    offset += line.size() + 1;
    std::istringstream ls(line);
    std::string key, v;
    ls >> key;
    if (key.empty() || key[0] == '#') continue;
    std::vector<std::string>* list = key == "FIELDS" ? &fields
                                     : key == "SIZE" ? &sizes
                                     : key == "TYPE" ? &types
                                                     : nullptr;
    if (list)
      while (ls >> v) list->push_back(v);
    if (key == "WIDTH") ls >> width;
    if (key == "HEIGHT") ls >> height;
    if (key == "POINTS") ls >> points;
    if (key == "DATA") {
      ls >> v;
      EXPECT_EQ(v, "binary");
      break;
    }
  }
  EXPECT_EQ(fields.size(), sizes.size());
  EXPECT_EQ(fields.size(), types.size());
  EXPECT_EQ(width * height, points);
  size_t stride = 0;
  for (const auto& z : sizes) stride += std::stoul(z);
  EXPECT_EQ(data.size() - offset, stride * points) << "payload size";
  PointCloud c;
  const char* p = data.data() + offset;
  for (size_t i = 0; i < points; ++i) {
    float f[6] = {0};
    uint32_t rgb = 0;
    size_t at = 0;
    for (size_t k = 0; k < fields.size(); ++k) {
      const std::string& n = fields[k];
      if (n == "rgb") {
        EXPECT_EQ(types[k], "U");
        std::memcpy(&rgb, p + at, 4);
      } else {
        EXPECT_EQ(types[k], "F");
        const int slot = n == "x" ? 0 : n == "y" ? 1 : n == "z" ? 2 : n == "normal_x" ? 3 : n == "normal_y" ? 4 : 5;
        std::memcpy(&f[slot], p + at, 4);
      }
      at += std::stoul(sizes[k]);
    }
    p += stride;
    c.points.emplace_back(f[0], f[1], f[2]);
    c.normals.emplace_back(f[3], f[4], f[5]);
    c.colors_rgb.push_back({uint8_t(rgb >> 16), uint8_t(rgb >> 8), uint8_t(rgb)});
  }
  return c;
}

TEST_F(PlyTest, PcdRoundTripIsExact) {
  const PointCloud cloud = RandomCloud(257, 3);
  WritePcd(Path("map.pcd"), cloud, "metres, world frame");
  const PointCloud back = ReadPcdLikePcl(Path("map.pcd"));
  ASSERT_EQ(back.size(), cloud.size());
  for (size_t i = 0; i < cloud.size(); ++i) {
    EXPECT_EQ(back.points[i], cloud.points[i]);
    EXPECT_EQ(back.normals[i], cloud.normals[i]);
    EXPECT_EQ(back.colors_rgb[i], cloud.colors_rgb[i]);
  }
  EXPECT_NE(ReadAll(Path("map.pcd")).find("# metres, world frame\n"), std::string::npos);
}

TEST_F(PlyTest, PointsWithoutNormalAreDroppedAndTheRestRoundTrip) {
  PointCloud cloud = RandomCloud(50, 9);
  const PointCloud original = cloud;
  for (size_t i : {0, 17, 49}) cloud.normals[i].setZero();
  EXPECT_EQ(DropPointsWithoutNormal(&cloud), 3u);
  ASSERT_EQ(cloud.size(), 47u);
  EXPECT_EQ(cloud.points[0], original.points[1]);
  EXPECT_EQ(cloud.colors_rgb[16], original.colors_rgb[18]);
  WritePly(Path("m.ply"), cloud);
  const PointCloud back = ReadPlyPointCloud(Path("m.ply"));
  ASSERT_EQ(back.size(), 47u);
  for (const auto& n : back.normals) EXPECT_NEAR(n.norm(), 1.0f, 1e-5f);
  PointCloud bare;
  bare.points = original.points;
  EXPECT_EQ(DropPointsWithoutNormal(&bare), 0u) << "no normals at all: nothing to drop";
  EXPECT_EQ(bare.size(), original.size());
}

}  // namespace
}  // namespace recon
