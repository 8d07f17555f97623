#include "targets/identify.hpp"

#include <algorithm>
#include <cmath>
#include <tuple>

#include "targets/target_pose.hpp"

namespace sphered {

std::optional<cv::Matx33d> sphere_covariance(const SphereResult& s) {
  // A rejected sphere, or one whose uncertainty was not computed (NaN sigma),
  // has none: it cannot be weighted, so it takes no part in a pose.
  if (!s.valid) return std::nullopt;
  // The measurement's full covariance when it has one; else the line-of-sight
  // model from the per-axis sigma (a SphereResult from elsewhere).
  bool finite = true;
  for (int i = 0; i < 9; ++i) finite = finite && std::isfinite(s.cov_mm.val[i]);
  if (finite && s.cov_mm(0, 0) > 0 && s.cov_mm(1, 1) > 0 && s.cov_mm(2, 2) > 0 && cv::determinant(s.cov_mm) > 0)
    return s.cov_mm;
  return covariance_from_axis_sigma(s.position_mm, s.sigma_mm);
}

std::optional<cv::Matx33d> covariance_from_axis_sigma(const cv::Vec3d& p, const cv::Vec3d& sigma) {
  const double r = cv::norm(p);
  if (!(r > 0) || !std::isfinite(r)) return std::nullopt;
  for (int i = 0; i < 3; ++i)
    if (!std::isfinite(sigma[i]) || !(sigma[i] >= 0)) return std::nullopt;
  const cv::Vec3d n = p / r;
  // Normal equations of sum_i (a + b n_i^2 - s_i^2)^2 in (a, b).
  double s11 = 3, s12 = 0, s22 = 0, t1 = 0, t2 = 0;
  for (int i = 0; i < 3; ++i) {
    const double q = n[i] * n[i], v = sigma[i] * sigma[i];
    s12 += q, s22 += q * q, t1 += v, t2 += q * v;
  }
  const double det = s11 * s22 - s12 * s12;
  double a, b;
  if (det > 1e-9) {
    a = (t1 * s22 - t2 * s12) / det;
    b = (s11 * t2 - s12 * t1) / det;
  } else {  // n along an axis with equal weights: no information to split
    a = t1 / 3, b = 0;
  }
  // Positive definite, never below a hundredth of the mean variance in any
  // direction (the fit of three numbers can undershoot on one side).
  const double floor = 0.01 * t1 / 3;
  a = std::max(a, floor);
  b = std::max(b, floor - a);
  if (!(t1 > 0)) return std::nullopt;
  return a * cv::Matx33d::eye() + b * (n * n.t());
}

Identifier::Identifier(IdentifyParams params) : params_(std::move(params)), scale_history_(params_.targets.size()) {}

void Identifier::running_scale(std::size_t t, TargetResult& r) {
  const TargetSpec& T = params_.targets[t];
  auto& h = scale_history_[t];
  if (std::isfinite(r.scale_error_ppm) && std::isfinite(r.scale_sigma_ppm) && r.scale_sigma_ppm > 0) {
    h.emplace_back(r.scale_error_ppm, r.scale_sigma_ppm * r.scale_sigma_ppm);
    while (static_cast<int>(h.size()) > T.scale_window) h.pop_front();
  }
  if (h.empty()) return;
  double sw = 0, swe = 0;
  for (const auto& [e, v] : h) sw += 1 / v, swe += e / v;
  r.running_scale_error_ppm = swe / sw;
  r.running_scale_sigma_ppm = 1 / std::sqrt(sw);
  const std::size_t need = static_cast<std::size_t>(std::min(T.scale_window, 10));
  r.scale_alarm =
      T.max_scale_error_ppm > 0 && h.size() >= need && std::abs(r.running_scale_error_ppm) > T.max_scale_error_ppm;
}

void Identifier::assign_continuity(Measurement& m, std::vector<bool>& assigned, std::vector<bool>& id_used) const {
  struct Cand {
    double cost;
    std::size_t sphere, track;
  };
  std::vector<Cand> cands;
  for (std::size_t i = 0; i < m.spheres.size(); ++i) {
    if (assigned[i]) continue;
    const SphereResult& s = m.spheres[i];
    const bool has_pos = s.valid && std::isfinite(s.position_mm[0]) && std::isfinite(s.position_mm[2]);
    for (std::size_t k = 0; k < tracks_.size(); ++k) {
      const Track& t = tracks_[k];
      if (t.id >= 0 && static_cast<std::size_t>(t.id) < id_used.size() && id_used[static_cast<std::size_t>(t.id)])
        continue;
      double cost;
      if (has_pos && t.has_position) {
        double sig = 0;
        if (const auto c = sphere_covariance(s)) sig = std::sqrt((*c)(0, 0) + (*c)(1, 1) + (*c)(2, 2));
        const double gate = params_.radius_mm + params_.continuity_sigma * std::hypot(sig, t.sigma_mm);
        cost = cv::norm(s.position_mm - t.position_mm) / gate;
      } else {
        const double gate = std::max(1.0, std::min(s.ellipse.b, t.semi_minor_px));
        cost = cv::norm(s.center_px - t.center_px) / gate;
      }
      if (cost <= 1) cands.push_back({cost, i, k});
    }
  }
  // Nearest first; each sphere and each track at most once.
  std::sort(cands.begin(), cands.end(), [](const Cand& a, const Cand& b) { return a.cost < b.cost; });
  std::vector<bool> track_taken(tracks_.size(), false);
  for (const Cand& c : cands) {
    if (assigned[c.sphere] || track_taken[c.track]) continue;
    const int id = tracks_[c.track].id;
    if (static_cast<std::size_t>(id) >= id_used.size()) id_used.resize(static_cast<std::size_t>(id) + 1, false);
    if (id_used[static_cast<std::size_t>(id)]) continue;
    m.spheres[c.sphere].id = id;
    assigned[c.sphere] = true;
    track_taken[c.track] = true;
    id_used[static_cast<std::size_t>(id)] = true;
  }
}

void Identifier::identify(Measurement& m) {
  const auto& targets = params_.targets;
  std::vector<bool> assigned(m.spheres.size(), false);
  std::vector<bool> id_used(static_cast<std::size_t>(total_target_spheres(targets)) + m.spheres.size() + 1, false);
  for (SphereResult& s : m.spheres) s.id = -1, s.target = -1, s.target_sphere = -1;
  m.targets.clear();
  if (!targets.empty()) {
    std::vector<MeasuredSphere> ms;
    std::vector<std::size_t> back;  // ms index -> m.spheres index
    for (std::size_t i = 0; i < m.spheres.size(); ++i) {
      const SphereResult& s = m.spheres[i];
      if (!s.valid || !std::isfinite(s.position_mm[0]) || !std::isfinite(s.position_mm[1]) ||
          !std::isfinite(s.position_mm[2]))
        continue;
      ms.push_back({static_cast<int>(i), s.position_mm, sphere_covariance(s)});
      back.push_back(i);
    }
    const std::vector<TargetMatch> matches = match_targets(targets, ms);
    for (std::size_t t = 0; t < targets.size(); ++t) {
      TargetResult r = solve_target(targets[t], matches[t], ms);
      const bool identified = matches[t].matched >= 3 && !matches[t].ambiguous;
      const int first = target_first_id(targets, t);
      for (std::size_t k = 0; k < r.spheres.size(); ++k) {
        const int j = matches[t].index[k];
        r.spheres[k].id = -1;
        if (!identified || j < 0) continue;
        SphereResult& s = m.spheres[back[static_cast<std::size_t>(j)]];
        s.id = first + static_cast<int>(k);
        s.target = static_cast<int>(t);
        s.target_sphere = static_cast<int>(k);
        r.spheres[k].id = s.id;
        assigned[back[static_cast<std::size_t>(j)]] = true;
        id_used[static_cast<std::size_t>(s.id)] = true;
      }
      running_scale(t, r);
      m.targets.push_back(std::move(r));
    }
  }
  assign_continuity(m, assigned, id_used);
  // A sphere continuing a target's id keeps the target it was identified as.
  for (std::size_t i = 0; i < m.spheres.size(); ++i) {
    SphereResult& s = m.spheres[i];
    if (!assigned[i] || s.target >= 0) continue;
    for (std::size_t t = 0; t < targets.size(); ++t) {
      const int first = target_first_id(targets, t);
      if (s.id >= first && s.id < first + static_cast<int>(targets[t].spheres_mm.size()))
        s.target = static_cast<int>(t), s.target_sphere = s.id - first;
    }
  }
  // New spheres: the lowest free id, above the targets' (those stay reserved
  // for the targets' spheres even while they are out of view). In image
  // order, so a first frame numbers its spheres left to right.
  std::vector<std::size_t> fresh;
  for (std::size_t i = 0; i < m.spheres.size(); ++i)
    if (!assigned[i]) fresh.push_back(i);
  std::sort(fresh.begin(), fresh.end(),
            [&](std::size_t a, std::size_t b) { return m.spheres[a].center_px.x < m.spheres[b].center_px.x; });
  std::size_t next = static_cast<std::size_t>(total_target_spheres(targets));
  for (std::size_t i : fresh) {
    while (next < id_used.size() && id_used[next]) ++next;
    if (next >= id_used.size()) id_used.resize(next + 1, false);
    m.spheres[i].id = static_cast<int>(next);
    id_used[next] = true;
  }
  std::sort(m.spheres.begin(), m.spheres.end(),
            [](const SphereResult& a, const SphereResult& b) { return a.id < b.id; });
  m.distances.clear();
  for (std::size_t i = 0; i < m.spheres.size(); ++i) {
    if (!m.spheres[i].valid) continue;
    for (std::size_t j = i + 1; j < m.spheres.size(); ++j) {
      if (!m.spheres[j].valid) continue;
      m.distances.push_back(
          {m.spheres[i].id, m.spheres[j].id, cv::norm(m.spheres[i].position_mm - m.spheres[j].position_mm)});
    }
  }
  tracks_.clear();
  for (const SphereResult& s : m.spheres) {
    Track t{s.id, false, s.position_mm, 0, s.center_px, s.ellipse.b};
    t.has_position = s.valid && std::isfinite(s.position_mm[0]) && std::isfinite(s.position_mm[2]);
    if (const auto c = sphere_covariance(s)) t.sigma_mm = std::sqrt((*c)(0, 0) + (*c)(1, 1) + (*c)(2, 2));
    tracks_.push_back(t);
  }
}

}  // namespace sphered
