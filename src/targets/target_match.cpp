#include "targets/target_match.hpp"

#include <algorithm>
#include <cmath>
#include <set>
#include <tuple>
#include <utility>

namespace sphered {

double distance_sigma_mm(const MeasuredSphere& a, const MeasuredSphere& b, double geometry_sigma_mm) {
  const cv::Vec3d d = a.position_mm - b.position_mm;
  const double n = cv::norm(d);
  double var = 2 * geometry_sigma_mm * geometry_sigma_mm;
  if (n > 0) {
    const cv::Vec3d u = d / n;
    if (a.cov) var += u.dot(*a.cov * u);
    if (b.cov) var += u.dot(*b.cov * u);
  }
  return std::sqrt(std::max(0.0, var));
}

namespace {

struct Search {
  const TargetSpec& T;
  std::span<const MeasuredSphere> S;
  const std::vector<bool>& excluded;
  long max_nodes;
  std::vector<std::vector<double>> nominal;  // nominal distances
  std::vector<std::vector<double>> measured;
  std::vector<std::vector<double>> tol;  // acceptance per measured pair
  std::vector<std::vector<double>> sig;  // sigma per measured pair
  std::vector<int> cur;
  std::vector<bool> used;
  int cur_matched = 0;
  double cur_cost = 0;
  int best = 0;
  std::vector<std::pair<std::vector<int>, double>> solutions;  // at the best count
  long nodes = 0;
  bool overflow = false;

  Search(const TargetSpec& t, std::span<const MeasuredSphere> s, const std::vector<bool>& ex, long mn)
      : T(t), S(s), excluded(ex), max_nodes(mn) {
    const std::size_t n = T.spheres_mm.size(), m = S.size();
    nominal.assign(n, std::vector<double>(n, 0));
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t j = 0; j < n; ++j) nominal[i][j] = cv::norm(T.spheres_mm[i] - T.spheres_mm[j]);
    measured.assign(m, std::vector<double>(m, 0));
    tol = sig = measured;
    for (std::size_t i = 0; i < m; ++i)
      for (std::size_t j = 0; j < m; ++j) {
        measured[i][j] = cv::norm(S[i].position_mm - S[j].position_mm);
        sig[i][j] = distance_sigma_mm(S[i], S[j], T.geometry_sigma_mm);
        tol[i][j] = T.match_tolerance_mm + T.match_sigma * sig[i][j];
      }
    cur.assign(n, -1);
    used.assign(m, false);
  }

  bool free(std::size_t j) const { return !used[j] && !(j < excluded.size() && excluded[j]); }

  void run(std::size_t k) {
    if (++nodes > max_nodes) {
      overflow = true;
      return;
    }
    const std::size_t n = cur.size();
    if (cur_matched + static_cast<int>(n - k) < best) return;
    if (k == n) {
      if (cur_matched < 2) return;
      if (cur_matched > best) {
        best = cur_matched;
        solutions.clear();
      }
      if (solutions.size() < 64) solutions.emplace_back(cur, cur_cost);
      return;
    }
    for (std::size_t j = 0; j < S.size() && !overflow; ++j) {
      if (!free(j)) continue;
      double add = 0;
      bool ok = true;
      for (std::size_t k2 = 0; k2 < k && ok; ++k2) {
        const int j2 = cur[k2];
        if (j2 < 0) continue;
        const double e = measured[j][static_cast<std::size_t>(j2)] - nominal[k][k2];
        ok = std::abs(e) <= tol[j][static_cast<std::size_t>(j2)];
        const double s = std::max(sig[j][static_cast<std::size_t>(j2)], 1e-9);
        add += (e / s) * (e / s);
      }
      if (!ok) continue;
      cur[k] = static_cast<int>(j);
      used[j] = true;
      ++cur_matched;
      cur_cost += add;
      run(k + 1);
      cur_cost -= add;
      --cur_matched;
      used[j] = false;
      cur[k] = -1;
    }
    if (!overflow) run(k + 1);  // target sphere k not in view
  }
};

}  // namespace

TargetMatch match_target(const TargetSpec& target, std::span<const MeasuredSphere> spheres,
                         const std::vector<bool>& excluded, long max_nodes) {
  TargetMatch out;
  out.index.assign(target.spheres_mm.size(), -1);
  Search s(target, spheres, excluded, max_nodes);
  s.run(0);
  if (s.solutions.empty()) return out;
  const auto best = std::min_element(s.solutions.begin(), s.solutions.end(),
                                     [](const auto& a, const auto& b) { return a.second < b.second; });
  out.index = best->first;
  out.cost = best->second;
  out.matched = s.best;
  out.ambiguous = s.overflow || s.solutions.size() > 1;
  if (s.best == 2) {
    // Which unordered pair of target spheres, on which unordered pair of
    // measured spheres: a distance is usable when all solutions agree.
    std::set<std::pair<std::pair<int, int>, std::pair<int, int>>> pairs;
    for (const auto& [idx, cost] : s.solutions) {
      std::vector<int> k, j;
      for (std::size_t i = 0; i < idx.size(); ++i)
        if (idx[i] >= 0) k.push_back(static_cast<int>(i)), j.push_back(idx[i]);
      pairs.insert({{k[0], k[1]}, {std::min(j[0], j[1]), std::max(j[0], j[1])}});
    }
    out.distance_only = pairs.size() == 1 && !s.overflow;
  }
  return out;
}

std::vector<TargetMatch> match_targets(const std::vector<TargetSpec>& targets,
                                       std::span<const MeasuredSphere> spheres) {
  std::vector<TargetMatch> out(targets.size());
  std::vector<bool> excluded(spheres.size(), false), done(targets.size(), false);
  for (std::size_t round = 0; round < targets.size(); ++round) {
    std::vector<TargetMatch> trial(targets.size());
    int pick = -1;
    for (std::size_t t = 0; t < targets.size(); ++t) {
      if (done[t]) continue;
      trial[t] = match_target(targets[t], spheres, excluded);
      if (pick < 0) {
        pick = static_cast<int>(t);
        continue;
      }
      const TargetMatch& a = trial[t];
      const TargetMatch& b = trial[static_cast<std::size_t>(pick)];
      // Unambiguous identities first, then the larger match, then the better fit.
      const auto key = [](const TargetMatch& x) {
        return std::make_tuple(x.matched >= 3 && !x.ambiguous, x.matched, -x.cost);
      };
      if (key(a) > key(b)) pick = static_cast<int>(t);
    }
    if (pick < 0) break;
    const auto p = static_cast<std::size_t>(pick);
    out[p] = trial[p];
    done[p] = true;
    // Only identified spheres are taken: a 2-sphere or ambiguous match does
    // not know which measured sphere is which, and may be another target's.
    if (out[p].matched >= 3 && !out[p].ambiguous)
      for (int j : out[p].index)
        if (j >= 0) excluded[static_cast<std::size_t>(j)] = true;
  }
  return out;
}

}  // namespace sphered
