// Rooms for the place-recognition experiments (seed 004, section V): many synthetic rooms
// (synthetic_scene.h) of different sizes and furniture, the database spot of each, spots moved and
// turned from it (the tolerance test), and people standing or walking in front of the scanner.
//
// Room i of MakeSyntheticRooms(n, seed): wall distance d (the sensor's distance to the front wall)
// in [2.5, 6] m, the lateral camera band (which widens the room by its width) in [0, 4] m, ceiling
// in [2.5, 3.6] m, sensor height in [1.0, 1.6] m, and its own furniture seed; the room is
// [x_min, x_max] x [-(d + 1.5), 0] x [0, height] (synthetic_scene.h). Textures are coarse (laser
// scans do not see them; building is then fast).
// The database spot: centre of the camera band, y = -d, the sensor height, looking at the front
// wall (world +y) with the camera-convention sensor frame (x right, y down, z forward) of the
// tilting 2-D scanner. Everything depends only on the arguments (seeded, no global state).
#pragma once

#include <cstdint>
#include <vector>

#include "pipeline/core/types.h"
#include "pipeline/sources/synthetic_scene.h"

namespace recon {

std::vector<SyntheticSceneOptions> MakeSyntheticRooms(int n, uint64_t seed);

// world_from_sensor of the database spot moved by (dx, dy) m in the world's horizontal plane and
// turned by yaw_deg about the vertical (positive: to the left, counter-clockwise seen from above).
Rigid3d RoomSpot(const SyntheticScene& scene, double dx_m = 0.0, double dy_m = 0.0, double yaw_deg = 0.0);

// count persons (0.5 x 0.3 x 1.8 m boxes) standing at distance_m from the sensor, at bearings
// spread over +-60 degrees of its forward direction (seeded jitter), kept 0.3 m inside the room.
std::vector<SyntheticBox> StandingPeople(const SyntheticScene& scene, const Rigid3d& world_from_sensor, int count,
                                         double distance_m, uint64_t seed);
// count persons walking at speed_m_s on straight lines (seeded start 1.5-4 m in front of the
// sensor, seeded direction), positions at time t_s, kept inside the room.
std::vector<SyntheticBox> WalkingPeople(const SyntheticScene& scene, const Rigid3d& world_from_sensor, int count,
                                        double speed_m_s, double t_s, uint64_t seed);

}  // namespace recon
