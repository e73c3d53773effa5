// The only translation unit that includes Embree.

#include "metro/index/embree_index.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "metro/core/error.h"

namespace metro {

struct EmbreeIndex::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }
};

namespace {

float down(double x) {
  float f = static_cast<float>(x);
  return static_cast<double>(f) > x ? std::nextafter(f, -INFINITY) : f;
}
float up(double x) {
  float f = static_cast<float>(x);
  return static_cast<double>(f) < x ? std::nextafter(f, INFINITY) : f;
}

struct QueryState {
  const std::vector<GridTriangle>* tris;
  const std::vector<std::uint32_t>* ids;
  Vec3 p;
  double slack;  // |p - (float)p|: Embree's ball is centred on the float point
  NearestHit best;
};

}  // namespace

struct EmbreeCallbacks {
  static void bounds(const RTCBoundsFunctionArguments* args) {
    const auto* self = static_cast<const EmbreeIndex*>(args->geometryUserPtr);
    const GridTriangle& t = self->tris_[args->primID];
    RTCBounds* b = args->bounds_o;
    b->lower_x = down(std::min({t.a.x, t.b.x, t.c.x}));
    b->lower_y = down(std::min({t.a.y, t.b.y, t.c.y}));
    b->lower_z = down(std::min({t.a.z, t.b.z, t.c.z}));
    b->upper_x = up(std::max({t.a.x, t.b.x, t.c.x}));
    b->upper_y = up(std::max({t.a.y, t.b.y, t.c.y}));
    b->upper_z = up(std::max({t.a.z, t.b.z, t.c.z}));
  }

  static bool query(RTCPointQueryFunctionArguments* args) {
    auto* st = static_cast<QueryState*>(args->userPtr);
    const std::uint32_t prim = args->primID;
    const GridTriangle& t = (*st->tris)[prim];
    ClosestPoint cp = closest_point(st->p, t);
    const std::uint32_t face = (*st->ids)[prim];
    if (cp.distance2 < st->best.d2 || (cp.distance2 == st->best.d2 && face < st->best.face)) {
      st->best.d2 = cp.distance2;
      st->best.face = face;
      st->best.local = prim;
      st->best.point = cp.point;
      st->best.feature = cp.feature;
      // Shrink the search radius (outwards-rounded, so ties are still visited).
      float r = up((std::sqrt(cp.distance2) + st->slack) * (1 + 1e-7));
      if (r < args->query->radius) {
        args->query->radius = r;
        return true;
      }
    }
    return false;
  }
};

EmbreeIndex::EmbreeIndex(const std::vector<StoredTriangle>& triangles) : impl_(std::make_unique<Impl>()) {
  tris_.reserve(triangles.size());
  ids_.reserve(triangles.size());
  for (const auto& t : triangles) {
    tris_.push_back(prepare_triangle(t.v[0], t.v[1], t.v[2]));
    ids_.push_back(t.face);
  }
  impl_->device = rtcNewDevice(nullptr);
  if (!impl_->device) throw IoError("Embree: cannot create a device (error " + std::to_string(rtcGetDeviceError(nullptr)) + ")");
  impl_->scene = rtcNewScene(impl_->device);
  rtcSetSceneBuildQuality(impl_->scene, RTC_BUILD_QUALITY_HIGH);
  RTCGeometry g = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_USER);
  rtcSetGeometryUserPrimitiveCount(g, static_cast<unsigned>(tris_.size()));
  rtcSetGeometryUserData(g, this);
  rtcSetGeometryBoundsFunction(g, &EmbreeCallbacks::bounds, this);
  rtcSetGeometryPointQueryFunction(g, &EmbreeCallbacks::query);
  rtcCommitGeometry(g);
  rtcAttachGeometry(impl_->scene, g);
  rtcReleaseGeometry(g);
  rtcCommitScene(impl_->scene);
  RTCError err = rtcGetDeviceError(impl_->device);
  if (err != RTC_ERROR_NONE) throw IoError("Embree: scene build failed (error " + std::to_string(err) + ")");
}

EmbreeIndex::~EmbreeIndex() = default;

NearestHit EmbreeIndex::nearest(const Vec3& p) const {
  RTCPointQuery q;
  q.x = static_cast<float>(p.x);
  q.y = static_cast<float>(p.y);
  q.z = static_cast<float>(p.z);
  const double slack = norm(p - Vec3{q.x, q.y, q.z});
  QueryState st{&tris_, &ids_, p, slack, NearestHit()};
  q.time = 0;
  q.radius = INFINITY;
  RTCPointQueryContext ctx;
  rtcInitPointQueryContext(&ctx);
  rtcPointQuery(impl_->scene, &q, &ctx, nullptr, &st);
  return st.best;
}

}  // namespace metro
