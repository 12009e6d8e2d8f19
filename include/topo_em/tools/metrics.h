// Agreement between a clustering (the map states an observation was assigned to) and reference
// labels (places named by hand): the scores the offline tool prints and the evaluation scripts
// compare against scikit-learn. Pure STL, no Eigen, no ROS.
//
// All scores are symmetric in the two labelings except purity and the majority mapping, which
// read the first argument as the clustering and the second as the reference classes. The
// conventions follow scikit-learn 1.2 (sklearn.metrics) so that both sides of a comparison
// mean the same number:
//   adjustedRandIndex            == adjusted_rand_score(classes, clusters)
//   normalizedMutualInformation  == normalized_mutual_info_score(classes, clusters)  (arithmetic mean)
#pragma once

#include <cstddef>
#include <map>
#include <string>
#include <vector>

namespace topo_em {
namespace tools {

/// Labels as dense integer codes, with the names they stand for: codes[i] indexes names.
struct EncodedLabels {
  std::vector<int> codes;          ///< one per sample
  std::vector<std::string> names;  ///< distinct labels, sorted (so codes are reproducible)
};

/// Sorted distinct strings -> codes 0..K-1.
EncodedLabels encodeLabels(const std::vector<std::string>& labels);

/// Counts n_kc of samples in cluster k and class c.
struct ContingencyTable {
  std::vector<int> clusters;                     ///< distinct cluster codes, ascending (rows)
  std::vector<int> classes;                      ///< distinct class codes, ascending (columns)
  std::vector<std::vector<std::size_t>> counts;  ///< clusters.size() x classes.size()
  std::size_t total = 0;                         ///< n, the number of samples
};

/// Throws std::invalid_argument when the sizes differ (the only misuse; any codes are allowed).
ContingencyTable contingencyTable(const std::vector<int>& clusters, const std::vector<int>& classes);

/// Adjusted Rand index (Hubert & Arabie 1985) [1], in [-1, 1]; 1 = the same partition up to
/// renaming, ~0 = chance. Computed from pair counts as scikit-learn does; 1 when the pair
/// confusion has no disagreement at all (empty input, one sample, both labelings trivial alike).
double adjustedRandIndex(const ContingencyTable& table);
double adjustedRandIndex(const std::vector<int>& clusters, const std::vector<int>& classes);

/// Mutual information I(U; V) of the two labelings [nats], >= 0.
double mutualInformation(const ContingencyTable& table);
/// Shannon entropy of the row (clusters) / column (classes) marginal [nats].
double clusterEntropy(const ContingencyTable& table);
double classEntropy(const ContingencyTable& table);

/// Normalised mutual information I / ((H(U) + H(V)) / 2) [1], in [0, 1]. 1 when both
/// labelings have a single label (or no sample); 0 when I = 0 otherwise.
double normalizedMutualInformation(const ContingencyTable& table);
double normalizedMutualInformation(const std::vector<int>& clusters, const std::vector<int>& classes);

/// Purity (1/n) sum_k max_c n_kc [1], in (0, 1]: the share of samples whose cluster's majority
/// class is their own. 1 for no sample. Over-segmentation is not penalised (one cluster per
/// sample has purity 1): read it with the number of clusters and ARI/NMI.
double purity(const ContingencyTable& table);
double purity(const std::vector<int>& clusters, const std::vector<int>& classes);

/// Cluster -> its most frequent class (ties: the smallest class code).
std::map<int, int> majorityMapping(const ContingencyTable& table);

/// Share of samples whose cluster maps to their class under `mapping` [1]; a cluster missing
/// from the mapping counts as wrong. With the mapping learned on the same samples this equals
/// purity(); with one learned on a mapping run it scores a localisation run on other data.
/// 1 for no sample. Throws std::invalid_argument when the sizes differ.
double mappedAccuracy(const std::map<int, int>& mapping, const std::vector<int>& clusters,
                      const std::vector<int>& classes);

/// The scores the offline tool prints.
struct ClusteringScores {
  std::size_t samples = 0;
  std::size_t clusters = 0;  ///< distinct clusters among the samples
  std::size_t classes = 0;   ///< distinct classes among the samples
  double adjusted_rand_index = 1.0;
  double normalized_mutual_information = 1.0;
  double purity = 1.0;
};
ClusteringScores scoreClustering(const ContingencyTable& table);

/// The table as aligned text: one row per cluster (named by cluster_names[code] when given,
/// else the code), one column per class (class_names likewise), a total row and column.
std::string formatContingencyTable(const ContingencyTable& table, const std::vector<std::string>& cluster_names = {},
                                   const std::vector<std::string>& class_names = {});

}  // namespace tools
}  // namespace topo_em
