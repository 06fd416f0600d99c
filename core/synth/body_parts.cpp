#include "core/synth/body_parts.h"

#include "core/rig/skeleton.h"

#include <cmath>

namespace autorig::synth {
namespace {

using enum rig::Joint;

double lerp(double a, double b, double t) { return a + (b - a) * t; }

// A frame whose column 0 is `dir` (a limb axis) and column 2 stays close to world +z.
Mat3 limb_frame(const Vec3& dir) {
  Mat3 f;
  f.col(0) = dir.normalized();
  Vec3 front = Vec3::UnitZ() - f.col(0).dot(Vec3::UnitZ()) * f.col(0);
  if (front.norm() < 1e-6) front = Vec3::UnitX();
  f.col(2) = front.normalized();
  f.col(1) = f.col(2).cross(f.col(0));
  return f;
}

struct Builder {
  const Proportions& p;
  const JointMatrix& j;
  std::vector<Primitive> out;
  double s;  // body scale (≈ 1.52 m for a 1.75 m adult)

  Vec3 at(int joint) const { return j.col(joint); }
  void add(const Primitive& prim) { out.push_back(prim); }
};

struct TorsoSize {
  Vec3 pelvis, chest;  // semi-axes, for the clothing that wraps them
  Vec3 pelvis_centre, chest_centre;
};

TorsoSize torso(Builder& b) {
  const Proportions& p = b.p;
  const double s = b.s, m = p.mass;
  const double coat = p.clothing.coat ? 1.05 : 1.0;
  const double k = 0.04 * s;
  TorsoSize t;
  t.pelvis_centre = b.at(kHips) + Vec3(0, -0.025 * s, -0.005 * s);
  t.pelvis = Vec3(p.hip_half + 0.048 * s * std::pow(m, 0.8), 0.075 * s, 0.066 * s * m);
  b.add(ellipsoid(kHips, t.pelvis_centre, t.pelvis, 0.0));
  b.add(ellipsoid(kSpine, b.at(kSpine) + Vec3(0, 0.04 * s, 0.004 * s),
                  Vec3(0.092 * s * m, 0.085 * s, 0.064 * s * m * (1 + 0.25 * p.belly)) * coat, k));
  if (p.belly > 0.0)
    b.add(ellipsoid(kSpine, b.at(kSpine) + Vec3(0, 0.035 * s, (0.02 + 0.03 * p.belly) * s * m),
                    Vec3(0.085 * s * m, 0.075 * s, (0.055 + 0.02 * p.belly) * s * m), k));
  t.chest_centre = b.at(kChest) + Vec3(0, 0.035 * s, 0.006 * s);
  t.chest = Vec3(0.112 * s * std::pow(m, 0.9), 0.1 * s, 0.072 * s * m) * coat;
  b.add(ellipsoid(kChest, t.chest_centre, t.chest, k));
  if (p.bust > 0.0) {
    const double r = (0.6 + 0.4 * p.bust) * s;
    for (const double side : {1.0, -1.0})
      b.add(ellipsoid(kChest,
                      t.chest_centre + Vec3(side * 0.048 * s, 0.01 * s, t.chest.z() - 0.02 * r),
                      Vec3(0.05, 0.045, 0.04) * r, 0.03 * s));
  }
  b.add(ellipsoid(kUpperChest, b.at(kUpperChest) + Vec3(0, 0.03 * s, -0.004 * s),
                  Vec3(0.78 * p.shoulder_half + 0.01 * s, 0.075 * s, 0.062 * s * std::pow(m, 0.8)) * coat,
                  k));
  // Spine connectors keep the torso in one piece when the spine bends.
  const double rc = 0.06 * s * m;
  for (const int joint : {kHips, kSpine, kChest})
    b.add(round_cone(joint, b.at(joint), rc, b.at(joint + 1), rc, k));
  return t;
}

void arms(Builder& b) {
  const Proportions& p = b.p;
  const double s = b.s, g = p.limb_girth;
  const double sleeve = p.clothing.coat ? 0.008 * s : 0.0;
  for (const int o : {0, 4}) {
    const int shoulder = kLShoulder + o, upper = kLUpperArm + o, lower = kLLowerArm + o,
              hand = kLHand + o;
    b.add(round_cone(shoulder, b.at(shoulder), 0.042 * s * std::sqrt(p.mass), b.at(upper),
                     0.036 * s * g, 0.035 * s));
    b.add(ellipsoid(upper, b.at(upper) + Vec3(0, 0.004 * s, 0), Vec3::Constant(0.04 * s * g + sleeve),
                    0.03 * s));
    b.add(round_cone(upper, b.at(upper), 0.031 * s * g + sleeve, b.at(lower), 0.023 * s * g + sleeve,
                     0.03 * s));
    b.add(round_cone(lower, b.at(lower), 0.025 * s * g + sleeve, b.at(hand), 0.0165 * s * g + sleeve,
                     0.025 * s));
    const Vec3 dir = (b.at(hand) - b.at(lower)).normalized();
    // Palm down in the rest pose: thickness along the vertical perpendicular of the arm.
    Mat3 f;
    f.col(0) = dir;
    f.col(2) = Vec3::UnitZ();
    f.col(1) = f.col(2).cross(f.col(0));
    b.add(ellipsoid(hand, b.at(hand) + 0.45 * p.hand * dir,
                    Vec3(0.5 * p.hand, 0.11 * p.hand * std::sqrt(g), 0.23 * p.hand), 0.02 * s, f));
  }
}

void legs(Builder& b) {
  const Proportions& p = b.p;
  const double s = b.s, g = p.limb_girth;
  for (const int o : {0, 4}) {
    const int upper = kLUpperLeg + o, lower = kLLowerLeg + o, foot = kLFoot + o, toe = kLToe + o;
    b.add(round_cone(upper, b.at(upper), 0.056 * s * g * std::sqrt(p.mass), b.at(lower),
                     0.036 * s * g, 0.04 * s));
    b.add(round_cone(lower, b.at(lower), 0.037 * s * g, b.at(foot), 0.023 * s * g, 0.03 * s));
    const Vec3 shin = b.at(foot) - b.at(lower);
    b.add(ellipsoid(lower, b.at(lower) + 0.3 * shin + Vec3(0, 0, -0.012 * s),
                    Vec3(0.28 * shin.norm(), 0.037 * s * g, 0.04 * s * g), 0.03 * s, limb_frame(shin)));
    const double rh = 0.024 * s, rball = 0.021 * s, rtip = 0.016 * s;
    const Vec3 heel(b.at(foot).x(), rh, b.at(foot).z() - 0.2 * p.foot);
    const Vec3 ball(b.at(toe).x(), rball, b.at(toe).z());
    const Vec3 tip(b.at(toe).x(), rtip, b.at(toe).z() + 0.27 * p.foot);
    b.add(round_cone(foot, b.at(foot), 0.024 * s * g, heel, rh, 0.025 * s));
    b.add(round_cone(foot, heel, rh, ball, rball, 0.025 * s));
    b.add(round_cone(toe, ball, rball, tip, rtip, 0.02 * s));
  }
}

void head(Builder& b) {
  const Proportions& p = b.p;
  const double s = b.s, hh = p.head_height;
  const double y_head = b.at(kHead).y();
  const double neck_r = 0.034 * s * (0.85 + 0.15 * p.mass);
  b.add(round_cone(kNeck, b.at(kNeck), neck_r * 1.05, b.at(kHead), neck_r, 0.035 * s));
  const Vec3 centre(0, y_head + 0.35 * hh, 0.02 * hh);
  const Vec3 radii(0.5 * p.head_width * hh, 0.5 * hh, 0.42 * hh * (p.stylized ? 1.1 : 1.0));
  b.add(ellipsoid(kHead, centre, radii, 0.03 * s));
  if (!p.stylized)
    b.add(ellipsoid(kHead, Vec3(0, y_head + 0.02 * hh, 0.12 * hh),
                    Vec3(0.39 * p.head_width * hh, 0.17 * hh, 0.26 * hh), 0.06 * hh));
  b.add(ellipsoid(kHead, Vec3(0, y_head + 0.3 * hh, centre.z() + radii.z() - 0.02 * hh),
                  Vec3(0.06, 0.1, 0.08) * hh * (p.stylized ? 0.6 : 1.0), 0.05 * hh));
  for (const double side : {1.0, -1.0})
    b.add(ellipsoid(kHead, Vec3(side * radii.x(), y_head + 0.33 * hh, -0.02 * hh),
                    Vec3(0.05, 0.13, 0.09) * hh, 0.04 * hh));

  const Clothing& c = p.clothing;
  if (c.long_hair) {
    // A cap over the skull and a flat, tapering fall from the back of the head that
    // hangs just behind the shoulder blades.
    b.add(ellipsoid(kHead, centre + Vec3(0, 0.04 * hh, -0.04 * hh), radii * 1.07, 0.03 * hh));
    const double back = 0.072 * s * p.mass * (p.clothing.coat ? 1.05 : 1.0);
    const double hem_y = lerp(b.at(kNeck).y(), b.at(kChest).y(), c.hair_length);
    const double top_r = 0.95 * radii.x(), hem_r = 0.8 * radii.x(), squash = 0.4;
    b.add(capped_cone(kHead, Vec3(0, y_head + 0.4 * hh, -0.2 * hh), top_r,
                      Vec3(0, hem_y, -back - squash * hem_r + 0.01 * s), hem_r, 0.03 * s, squash,
                      0.012 * s));
  }
  switch (c.head_piece) {
    case HeadPiece::kNone:
      break;
    case HeadPiece::kHelmet:
      b.add(ellipsoid(kHead, centre + Vec3(0, 0.06 * hh, -0.01 * hh),
                      radii.cwiseProduct(Vec3(1.18, 1.1, 1.16)), 0.015 * s));
      break;
    case HeadPiece::kHat: {
      const double y0 = p.height - 0.3 * hh;
      const double brim = std::max(0.08 * hh, 0.03 * s);
      b.add(capped_cone(kHead, Vec3(0, y0, centre.z()), 1.6 * radii.x(), Vec3(0, y0 + brim, centre.z()),
                        1.6 * radii.x(), 0.01 * s, 1.0, 0.01 * s));
      b.add(capped_cone(kHead, Vec3(0, y0, centre.z()), 0.95 * radii.x(),
                        Vec3(0, y0 + 0.55 * hh, centre.z()), 0.85 * radii.x(), 0.02 * s, 1.0, 0.01 * s));
      break;
    }
    case HeadPiece::kBigHair:
      b.add(ellipsoid(kHead, centre + Vec3(0, 0.12 * hh, -0.08 * hh),
                      radii.cwiseProduct(Vec3(1.35, 1.25, 1.35)), 0.04 * hh));
      break;
  }
}

void clothing(Builder& b, const TorsoSize& t) {
  const Proportions& p = b.p;
  const Clothing& c = p.clothing;
  const double s = b.s;
  const double hip_y = b.at(kLUpperLeg).y(), knee_y = b.at(kLLowerLeg).y(),
               ankle_y = b.at(kLFoot).y();
  const double squash = t.pelvis.z() / t.pelvis.x();
  if (c.skirt) {
    const double hem_y = lerp(0.5 * (hip_y + knee_y), 0.5 * (knee_y + ankle_y), c.skirt_length);
    const double top = 0.98 * t.pelvis.x();
    const double hem = std::max(top * c.skirt_flare, std::abs(b.at(kLLowerLeg).x()) + 0.06 * s);
    const Vec3 waist(0, b.at(kSpine).y() + 0.02 * s, t.pelvis_centre.z());
    b.add(capped_cone(kHips, waist, top, Vec3(0, hem_y, waist.z() - 0.01 * s), hem, 0.015 * s,
                      squash, 0.01 * s));
  }
  if (c.coat) {
    const double hem_y = lerp(b.at(kHips).y() - 0.08 * s, knee_y + 0.05 * s, c.coat_length);
    const Vec3 chest(0, t.chest_centre.y(), t.chest_centre.z());
    const Vec3 hips(0, b.at(kHips).y(), t.pelvis_centre.z());
    b.add(capped_cone(kSpine, chest, 1.04 * t.chest.x(), hips, 1.06 * t.pelvis.x(), 0.03 * s,
                      0.8, 0.02 * s));
    const double hem = 1.08 * t.pelvis.x() + 0.03 * s;
    b.add(capped_cone(kHips, hips, 1.06 * t.pelvis.x(), Vec3(0, hem_y, hips.z() - 0.01 * s), hem,
                      0.03 * s, 0.8, 0.01 * s));
  }
}

}  // namespace

std::vector<Primitive> build_body(const Proportions& p, const JointMatrix& joints) {
  Builder b{p, joints, {}, p.body()};
  b.out.reserve(64);
  const TorsoSize t = torso(b);
  arms(b);
  legs(b);
  head(b);
  clothing(b, t);
  return std::move(b.out);
}

}  // namespace autorig::synth
