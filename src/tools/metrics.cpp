#include "topo_em/tools/metrics.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace topo_em {
namespace tools {

namespace {

void requireSameSize(std::size_t a, std::size_t b) {
  if (a != b)
    throw std::invalid_argument("clustering has " + std::to_string(a) + " samples, the reference " +
                                std::to_string(b));
}

std::vector<int> sortedDistinct(std::vector<int> v) {
  std::sort(v.begin(), v.end());
  v.erase(std::unique(v.begin(), v.end()), v.end());
  return v;
}

std::size_t indexIn(const std::vector<int>& sorted, int code) {
  return static_cast<std::size_t>(std::lower_bound(sorted.begin(), sorted.end(), code) - sorted.begin());
}

std::vector<double> rowSums(const ContingencyTable& t) {
  std::vector<double> s(t.clusters.size(), 0.0);
  for (std::size_t k = 0; k < t.clusters.size(); ++k)
    for (std::size_t n : t.counts[k]) s[k] += static_cast<double>(n);
  return s;
}

std::vector<double> columnSums(const ContingencyTable& t) {
  std::vector<double> s(t.classes.size(), 0.0);
  for (const auto& row : t.counts)
    for (std::size_t c = 0; c < row.size(); ++c) s[c] += static_cast<double>(row[c]);
  return s;
}

double entropyOf(const std::vector<double>& counts, double total) {
  if (total <= 0.0) return 1.0;  // scikit-learn's entropy([]) is 1.0; only reached with n = 0
  double h = 0.0;
  for (double n : counts)
    if (n > 0.0) h -= (n / total) * (std::log(n) - std::log(total));
  return h;
}

std::string nameOf(int code, const std::vector<std::string>& names) {
  if (code >= 0 && static_cast<std::size_t>(code) < names.size()) return names[static_cast<std::size_t>(code)];
  return std::to_string(code);
}

}  // namespace

EncodedLabels encodeLabels(const std::vector<std::string>& labels) {
  EncodedLabels out;
  out.names = labels;
  std::sort(out.names.begin(), out.names.end());
  out.names.erase(std::unique(out.names.begin(), out.names.end()), out.names.end());
  out.codes.reserve(labels.size());
  for (const std::string& l : labels)
    out.codes.push_back(static_cast<int>(std::lower_bound(out.names.begin(), out.names.end(), l) - out.names.begin()));
  return out;
}

ContingencyTable contingencyTable(const std::vector<int>& clusters, const std::vector<int>& classes) {
  requireSameSize(clusters.size(), classes.size());
  ContingencyTable t;
  t.clusters = sortedDistinct(clusters);
  t.classes = sortedDistinct(classes);
  t.counts.assign(t.clusters.size(), std::vector<std::size_t>(t.classes.size(), 0));
  for (std::size_t i = 0; i < clusters.size(); ++i)
    ++t.counts[indexIn(t.clusters, clusters[i])][indexIn(t.classes, classes[i])];
  t.total = clusters.size();
  return t;
}

double adjustedRandIndex(const ContingencyTable& t) {
  // Pair confusion matrix as sklearn.metrics.cluster.pair_confusion_matrix (ordered pairs; the
  // factor 2 cancels). long double: the products below reach n^4.
  using Real = long double;
  const Real n = static_cast<Real>(t.total);
  Real sum_squares = 0;
  for (const auto& row : t.counts)
    for (std::size_t v : row) sum_squares += static_cast<Real>(v) * static_cast<Real>(v);
  Real rows_sq = 0, cols_sq = 0;
  for (double s : rowSums(t)) rows_sq += static_cast<Real>(s) * static_cast<Real>(s);
  for (double s : columnSums(t)) cols_sq += static_cast<Real>(s) * static_cast<Real>(s);
  const Real tp = sum_squares - n;      // same cluster, same class
  const Real fp = rows_sq - sum_squares;  // same cluster, different class
  const Real fn = cols_sq - sum_squares;  // different cluster, same class
  const Real tn = n * n - fp - fn - sum_squares;
  if (fn == 0 && fp == 0) return 1.0;
  const Real den = (tp + fn) * (fn + tn) + (tp + fp) * (fp + tn);
  if (den == 0) return 1.0;  // unreachable with fp or fn > 0; guards the division all the same
  return static_cast<double>(2 * (tp * tn - fn * fp) / den);
}

double adjustedRandIndex(const std::vector<int>& clusters, const std::vector<int>& classes) {
  return adjustedRandIndex(contingencyTable(clusters, classes));
}

double mutualInformation(const ContingencyTable& t) {
  if (t.total == 0) return 0.0;
  const double n = static_cast<double>(t.total);
  const std::vector<double> a = rowSums(t), b = columnSums(t);
  double mi = 0.0;
  for (std::size_t k = 0; k < t.clusters.size(); ++k)
    for (std::size_t c = 0; c < t.classes.size(); ++c) {
      const double nkc = static_cast<double>(t.counts[k][c]);
      if (nkc == 0.0) continue;
      // Term by term as sklearn.metrics.mutual_info_score, including its rounding of tiny terms.
      const double term = (nkc / n) * (std::log(nkc) - std::log(n)) + (nkc / n) * (-std::log(a[k] * b[c]) + 2.0 * std::log(n));
      if (std::abs(term) >= std::numeric_limits<double>::epsilon()) mi += term;
    }
  return std::max(0.0, mi);
}

double clusterEntropy(const ContingencyTable& t) { return entropyOf(rowSums(t), static_cast<double>(t.total)); }
double classEntropy(const ContingencyTable& t) { return entropyOf(columnSums(t), static_cast<double>(t.total)); }

double normalizedMutualInformation(const ContingencyTable& t) {
  if ((t.clusters.size() == 1 && t.classes.size() == 1) || (t.clusters.empty() && t.classes.empty())) return 1.0;
  const double mi = mutualInformation(t);
  if (mi == 0.0) return 0.0;
  const double normaliser =
      std::max(0.5 * (clusterEntropy(t) + classEntropy(t)), std::numeric_limits<double>::epsilon());
  return std::min(1.0, mi / normaliser);
}

double normalizedMutualInformation(const std::vector<int>& clusters, const std::vector<int>& classes) {
  return normalizedMutualInformation(contingencyTable(clusters, classes));
}

double purity(const ContingencyTable& t) {
  if (t.total == 0) return 1.0;
  std::size_t majority = 0;
  for (const auto& row : t.counts) majority += row.empty() ? 0 : *std::max_element(row.begin(), row.end());
  return static_cast<double>(majority) / static_cast<double>(t.total);
}

double purity(const std::vector<int>& clusters, const std::vector<int>& classes) {
  return purity(contingencyTable(clusters, classes));
}

std::map<int, int> majorityMapping(const ContingencyTable& t) {
  std::map<int, int> mapping;
  for (std::size_t k = 0; k < t.clusters.size(); ++k) {
    const auto& row = t.counts[k];
    // max_element keeps the first maximum: classes are ascending, so ties go to the smallest code.
    const std::size_t c = static_cast<std::size_t>(std::max_element(row.begin(), row.end()) - row.begin());
    mapping[t.clusters[k]] = t.classes[c];
  }
  return mapping;
}

double mappedAccuracy(const std::map<int, int>& mapping, const std::vector<int>& clusters,
                      const std::vector<int>& classes) {
  requireSameSize(clusters.size(), classes.size());
  if (clusters.empty()) return 1.0;
  std::size_t right = 0;
  for (std::size_t i = 0; i < clusters.size(); ++i) {
    const auto it = mapping.find(clusters[i]);
    if (it != mapping.end() && it->second == classes[i]) ++right;
  }
  return static_cast<double>(right) / static_cast<double>(clusters.size());
}

ClusteringScores scoreClustering(const ContingencyTable& t) {
  ClusteringScores s;
  s.samples = t.total;
  s.clusters = t.clusters.size();
  s.classes = t.classes.size();
  s.adjusted_rand_index = adjustedRandIndex(t);
  s.normalized_mutual_information = normalizedMutualInformation(t);
  s.purity = purity(t);
  return s;
}

std::string formatContingencyTable(const ContingencyTable& t, const std::vector<std::string>& cluster_names,
                                   const std::vector<std::string>& class_names) {
  std::vector<std::string> header{"state \\ label"};
  for (int c : t.classes) header.push_back(nameOf(c, class_names));
  header.push_back("total");
  std::vector<std::vector<std::string>> rows;
  std::vector<std::size_t> column_totals(t.classes.size(), 0);
  for (std::size_t k = 0; k < t.clusters.size(); ++k) {
    std::vector<std::string> row{nameOf(t.clusters[k], cluster_names)};
    std::size_t total = 0;
    for (std::size_t c = 0; c < t.classes.size(); ++c) {
      row.push_back(std::to_string(t.counts[k][c]));
      total += t.counts[k][c];
      column_totals[c] += t.counts[k][c];
    }
    row.push_back(std::to_string(total));
    rows.push_back(std::move(row));
  }
  std::vector<std::string> last{"total"};
  for (std::size_t v : column_totals) last.push_back(std::to_string(v));
  last.push_back(std::to_string(t.total));
  rows.push_back(std::move(last));

  std::vector<std::size_t> width(header.size(), 0);
  for (std::size_t c = 0; c < header.size(); ++c) width[c] = header[c].size();
  for (const auto& row : rows)
    for (std::size_t c = 0; c < row.size(); ++c) width[c] = std::max(width[c], row[c].size());
  std::ostringstream out;
  auto emit = [&](const std::vector<std::string>& row) {
    for (std::size_t c = 0; c < row.size(); ++c) {
      if (c == 0) out << std::left << std::setw(static_cast<int>(width[c])) << row[c];
      else out << "  " << std::right << std::setw(static_cast<int>(width[c])) << row[c];
    }
    out << '\n';
  };
  emit(header);
  for (const auto& row : rows) emit(row);
  return out.str();
}

}  // namespace tools
}  // namespace topo_em
