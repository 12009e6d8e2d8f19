// Map files: a TopoMap as YAML (yaml-cpp). ROS-free; the map_server-like services and the
// offline tools both go through these functions.
//
// Format (version 2; version 1 files, which lack transition_counts, are read too). Every double is written as the shortest decimal that reads back as the
// same double (std::to_chars; at most 17 significant digits), so a save/load round trip is
// bit-exact:
//
//   format: topo_em_map
//   version: 1
//   feature_names: [laser_free_area_mean, ...]        # M names
//   feature_units: [m^2, ...]                         # M units, or [] when unknown
//   entropy_mode: normalized
//   covariance_type: full                             # full | diagonal | tied | tied_diagonal (optional:
//                                                     # absent = full, files written before it existed)
//   stamp: 1234.5                                     # [s]
//   report: {observations_used: 900, em_iterations: 12, log_likelihood: -1.2e3, delta: 0.01, converged: true}
//   states:                                           # N states
//     - {id: 0, weight: 0.5, observation_count: 450, entropy: -0.3,
//        mean: [M values], covariance: [[M values], ... M rows]}
//   graph_edges:                                      # derived, for viewers (plot_states.py): not read back
//     - {from: 0, to: 1, count: 1.04, share: 0.97}    # core::graphEdges of transition_counts, state ids
//   transitions: [[N values], ... N rows]             # or [] when not estimated
//   transition_counts: [[N values], ... N rows]       # soft counts [transitions], or [] when unknown (v2)
//
// A map's lineage (TopoMap::lineage) is not saved: it relates one re-fit's states to the map
// before it, which a loaded map does not replace. graph_edges is recomputed at every save from
// transition_counts with the default GraphEdgeParams and ignored on load.
#pragma once

#include <string>
#include <vector>

#include "topo_em/core/topo_map.h"

namespace topo_em {
namespace io {

/// The `version` this code writes; it reads kOldestMapFormatVersion..kMapFormatVersion.
/// Version 2 added transition_counts (and the derived graph_edges).
constexpr int kMapFormatVersion = 2;
constexpr int kOldestMapFormatVersion = 1;

/// The map as YAML text (format above). Does not validate: saveMap() does.
std::string mapToYaml(const core::TopoMap& map);

/// Parses YAML text into *map. Returns false with *error (may be null) saying what is wrong:
/// not YAML, not a map file, wrong version, a missing or mistyped field, sizes that disagree,
/// a non-finite value, an asymmetric or non-SPD covariance, or anything TopoMap::validate()
/// reports. *map is untouched unless it returns true. Never throws.
bool mapFromYaml(const std::string& text, core::TopoMap* map, std::string* error);

/// Writes the map to `path` atomically: to a temporary file in the same directory, flushed to
/// disk, then renamed over `path`, so a crash leaves the old file or the new one, never half of
/// one. Refuses a map that fails TopoMap::validate(). Returns false with *error on failure.
bool saveMap(const core::TopoMap& map, const std::string& path, std::string* error);

/// Reads and checks a map file (as mapFromYaml). *map is untouched unless it returns true.
bool loadMap(const std::string& path, core::TopoMap* map, std::string* error);

/// True when the map's features are exactly `expected_feature_names`, in order; otherwise false
/// with *error naming the difference (a map "of another feature set").
bool checkCompatible(const core::TopoMap& map, const std::vector<std::string>& expected_feature_names,
                     std::string* error);

}  // namespace io
}  // namespace topo_em
