// relight: new lights on old passes. N, P and albedo (and the material id) describe each pixel's
// surface; the renderer's own light shaders and illumination models light it again. With a beauty
// and the old lights' passes it also rebuilds the beauty (beauty − old + new). See docs/relight.md.
#include "core/cryptomatte.h"
#include "core/graph/kept.h"
#include "core/error.h"
#include "core/header_keys.h"
#include "core/plane.h"
#include "nodes/nodes.h"
#include "nodes/pixel_op.h"
#include "nodes/relight.h"
#include "nodes/relight/bounce.h"
#include "nodes/relight/fit.h"
#include "nodes/relight/planes.h"
#include "nodes/relight/screen_shadows.h"
#include "core/image_io.h"
#include "core/output_path.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <set>

namespace prism::nodes {

namespace {

const char* const kSlots[] = {"N",      "P",           "albedo",      "id",          "depth",        "coverage",
                              "cryptomatte", "beauty", "old_ambient", "old_diffuse", "old_specular", "old_group",
                              "old_direct", "old_diffuse_direct", "old_specular_direct"};
enum Slot {
  kN, kP, kAlbedo, kId, kDepth, kCoverage, kCryptomatte, kBeauty, kOldAmbient, kOldDiffuse, kOldSpecular, kOldGroup,
  kOldDirect, kOldDiffuseDirect, kOldSpecularDirect, kSlotCount
};

class Relight : public graph::Op {
  // What the node keeps across evaluations (graph::KeptState), defined with the code that makes it.
  struct KeptFit;
  struct KeptRemoval;
  struct KeptGeometry;
  struct LastBounce;

 public:
  void configure(graph::NodeContext& ctx) override {
    where_ = ctx.where();
    lights_ = relight::parseLights(ctx.json("lights"), where_, "parameter 'lights'");
    if (lights_.empty()) ctx.fail("lights", "expected at least one light");
    const auto& old = ctx.json("old_lights");
    if (!(old.is_array() && old.empty())) {
      // The lights as rendered: switching one off or soloing it would describe another render.
      const auto refuseKeys = [&](const nlohmann::json& light, const std::string& name) {
        for (const char* key : {"enabled", "solo"})
          if (light.is_object() && light.contains(key))
            ctx.fail("old_lights", name + ": '" + key + "' does not apply to the lights the render was made with");
      };
      if (old.is_array())
        for (size_t i = 0; i < old.size(); ++i) refuseKeys(old[i], "[" + std::to_string(i) + "]");
      else if (old.is_object())
        for (auto it = old.begin(); it != old.end(); ++it) refuseKeys(it.value(), "." + clipInput(it.key()));
      oldLights_ = relight::parseLights(old, where_, "parameter 'old_lights'");
      if (relight::directLights(oldLights_).empty())
        ctx.fail("old_lights", "expected at least one light that is not ambient: the residual compares direct light");
    }
    // What the last bounce a preview shows derives from besides its inputs: every parameter but
    // the lights a drag moves (the bounce's cut, its specular lobes, the materials...), so that a
    // preview after an edit of any of them does not show a bounce made without it.
    nlohmann::json unlit = ctx.params();
    unlit.erase("lights");
    unlitParams_ = graph::hashText(unlit.dump());
    // What the residual derives from besides its inputs: nothing a new light changes.
    residualParams_ = graph::hashText(old.dump() + '\0' + ctx.json("material").dump() + '\0' +
                                      ctx.json("materials").dump() + '\0' + ctx.json("camera").dump() + '\0' +
                                      ctx.json("pixel_filter").dump() + '\0' + ctx.json("shadow_resolution").dump());
    const auto& material = ctx.json("material");
    if (!(material.is_object() && material.empty()))
      uniform_ = relight::parseMaterial(material, where_, "parameter 'material'", true);
    const auto& materials = ctx.json("materials");
    if (materials.is_string()) {
      if (materials.get<std::string>() != "fit")
        ctx.fail("materials", "expected \"fit\", an array of materials by id or an object {\"name\": material}, got " +
                                  describeJson(materials));
      fit_ = true;
      if (oldLights_.empty())
        ctx.fail("materials", "\"fit\" fits the materials to the render's own lights: give them as 'old_lights'");
    } else if (materials.is_array()) {
      for (size_t i = 0; i < materials.size(); ++i)
        byId_.push_back(relight::parseMaterial(materials[i], where_, "parameter 'materials'[" + std::to_string(i) + "]",
                                               true));
      if (byId_.empty()) ctx.fail("materials", "expected one material per id, got an empty array");
    } else if (materials.is_object()) {
      for (auto it = materials.begin(); it != materials.end(); ++it)
        byName_[it.key()] =
            relight::parseMaterial(it.value(), where_, "parameter 'materials'." + it.key(), true);
    } else {
      ctx.fail("materials", "expected an array of materials by id or an object {\"name\": material}, got " +
                                describeJson(materials));
    }
    if (uniform_.model && (fit_ || !byId_.empty() || !byName_.empty()))
      ctx.fail("materials", "give either 'material' (one for every pixel) or 'materials' (per id), not both");
    // An output file as a write node's (resolved against --out-dir, #### taking a sequence's frame,
    // checked against the graph's other outputs and inputs); "" for none.
    if (!ctx.string("fit_file").empty()) {
      if (!fit_) ctx.fail("fit_file", "is where 'materials': \"fit\" writes its fit: give that with it");
      fitFile_ = ctx.outputFile("fit_file");
    }
    const auto& replaces = ctx.json("replaces");
    if (!replaces.is_array()) ctx.fail("replaces", "expected an array of the names of 'old_lights', got " + describeJson(replaces));
    for (const auto& name : replaces) {
      bool found = false;
      for (const Light* l : relight::directLights(oldLights_))
        found = found || (name.is_string() && l->name == name.get<std::string>());
      for (const auto& l : oldLights_)
        if (name.is_string() && l.light.name == name.get<std::string>() && l.light.type == LightType::Ambient)
          ctx.fail("replaces", "names " + describeJson(name) + ", an ambient light: the render's passes hold no "
                               "direct light of it to take out (remove an ambient pass with 'old_ambient')");
      if (!found) {
        std::string names;
        for (const Light* l : relight::directLights(oldLights_)) names += (names.empty() ? "" : ", ") + l->name;
        ctx.fail("replaces", "names " + describeJson(name) + ", which is not a direct light of 'old_lights' (" +
                                 (names.empty() ? std::string("there are none") : "they are: " + names) + ")");
      }
      if (std::find(replaces_.begin(), replaces_.end(), name.get<std::string>()) != replaces_.end())
        ctx.fail("replaces", "names " + describeJson(name) + " twice");
      replaces_.push_back(name.get<std::string>());
    }
    shadowPlanes_ = ctx.boolean("shadow_planes");
    shadowCurvature_ = ctx.boolean("shadow_curvature");
    bounce_ = ctx.boolean("bounce");
    ground_ = ctx.boolean("ground");
    if (ground_ && !bounce_) ctx.fail("ground", "the ground plane is a source of the bounce: give 'bounce': true with it");
    bounceSpecular_ = ctx.boolean("bounce_specular");
    cut_ = float(ctx.number("bounce_cut"));
    pixelFilter_ = float(ctx.number("pixel_filter"));
    shadowFactor_ = ctx.integer("shadow_resolution");
    if (shadowFactor_ != 0 && shadowFactor_ != 1 && shadowFactor_ != 2 && shadowFactor_ != 4)
      ctx.fail("shadow_resolution", "expected 1, 2 or 4 (shadows marched from one pixel of every n x n) or 0 (from "
                                    "the frame's size), got " + std::to_string(shadowFactor_));
    factor_ = ctx.integer("bounce_resolution");
    if (factor_ != 0 && factor_ != 1 && factor_ != 2 && factor_ != 4)
      ctx.fail("bounce_resolution", "expected 1, 2 or 4 (the bounce gathered at one pixel of every n x n) or 0 (from "
                                    "the frame's size), got " + std::to_string(factor_));
    if (bounceSpecular_ && !bounce_)
      ctx.fail("bounce_specular", "reflects the bounce's light: give 'bounce': true with it");
    cameraParam_ = ctx.json("camera");
    if (!cameraParam_.is_object()) ctx.fail("camera", "expected an object ({from, to, up, fov} or {\"blender\": {...}}), got " + describeJson(cameraParam_));
  }

  graph::Layout layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) override {
    sameDisplay(ctx, in);
    slot_.assign(kSlotCount, -1);
    for (int s = 0; s < kSlotCount; ++s)
      if (const auto k = ctx.input(kSlots[s])) slot_[s] = int(*k);
    auto expect = [&](int s, size_t n, const char* what) {
      if (slot_[s] < 0) return;
      const auto& c = in[size_t(slot_[s])].channels;
      if (c.size() != n)
        ctx.failInput(size_t(slot_[s]), "has channels " + describeChannels(c) + ": expected " + what);
      channels_[s] = c;
    };
    channels_.assign(kSlotCount, {});
    expect(kN, 3, "3 channels (a world-space normal, X Y Z)");
    expect(kP, 3, "3 channels (a world-space position, X Y Z)");
    expect(kAlbedo, 3, "3 channels (the surface colour, R G B)");
    expect(kId, 1, "1 channel (the material id, as material.id)");
    expect(kDepth, 1, "1 channel (distance along the camera axis, as depth.Z)");
    if (slot_[kCoverage] >= 0) {
      const auto& c = in[size_t(slot_[kCoverage])].channels;
      if (c.size() == 1) channels_[kCoverage] = c;
      else if (std::find(c.begin(), c.end(), "A") != c.end()) channels_[kCoverage] = {"A"};
      else ctx.failInput(size_t(slot_[kCoverage]), "has channels " + describeChannels(c) + ": expected 1 channel or an A");
    }
    expect(kOldAmbient, 3, "3 channels (R G B)");
    expect(kOldDiffuse, 3, "3 channels (R G B)");
    expect(kOldSpecular, 3, "3 channels (R G B)");
    expect(kOldGroup, 3, "3 channels (R G B: a light group such as passes.ViewLayer.Combined_key)");
    expect(kOldDirect, 3, "3 channels (R G B: the old lights' direct diffuse and specular light)");
    expect(kOldDiffuseDirect, 3, "3 channels (R G B: the old lights' direct diffuse light, Cycles' DiffDir x DiffCol)");
    expect(kOldSpecularDirect, 3, "3 channels (R G B: the old lights' direct glossy light, Cycles' GlossDir x GlossCol)");
    for (int s : {kOldDirect, kOldDiffuseDirect, kOldSpecularDirect})
      if (slot_[s] >= 0 && oldLights_.empty())
        ctx.failInput(size_t(slot_[s]), "is compared with the relight of the old lights: give them as 'old_lights'");
    if ((slot_[kOldDiffuseDirect] >= 0) != (slot_[kOldSpecularDirect] >= 0))
      ctx.failInput(size_t(std::max(slot_[kOldDiffuseDirect], slot_[kOldSpecularDirect])),
                    std::string("is half of the render's direct light, and '") +
                        (slot_[kOldDiffuseDirect] < 0 ? "old_diffuse_direct' (DiffDir x DiffCol)"
                                                      : "old_specular_direct' (GlossDir x GlossCol)") +
                        " is not given: give both");
    const bool split = slot_[kOldDiffuseDirect] >= 0;
    if ((fit_ || !replaces_.empty()) && !split)
      ctx.fail(fit_ ? "materials" : "replaces",
               std::string(fit_ ? "\"fit\" compares" : "removing an old light by its relight divides") +
                   " the render's direct diffuse and glossy light: give them as the 'old_diffuse_direct' (Cycles: "
                   "DiffDir x DiffCol) and 'old_specular_direct' (GlossDir x GlossCol) inputs");
    if (slot_[kOldDirect] < 0 && !split && !oldLights_.empty())
      ctx.fail("old_lights", "the residual compares their relight with the render's direct light: give it as the "
                             "'old_direct' input (Cycles: DiffDir x DiffCol + GlossDir x GlossCol), or as "
                             "'old_diffuse_direct' and 'old_specular_direct'");
    if (!replaces_.empty() && slot_[kBeauty] < 0)
      ctx.fail("replaces", "takes the old lights out of a beauty: give the 'beauty' input");
    if (!replaces_.empty())
      for (int s : {kOldAmbient, kOldDiffuse, kOldSpecular, kOldGroup})
        if (slot_[s] >= 0)
          ctx.fail("replaces", std::string("takes the old lights out by their relight, for a render without their "
                                           "passes; the '") + kSlots[s] + "' input takes a light out already: give one "
                                           "or the other");
    if (slot_[kBeauty] >= 0) {
      const auto& c = in[size_t(slot_[kBeauty])].channels;
      const bool rgb = c.size() >= 3 && c[0] == "R" && c[1] == "G" && c[2] == "B";
      if (!rgb || c.size() > 4 || (c.size() == 4 && c[3] != "A"))
        ctx.failInput(size_t(slot_[kBeauty]), "has channels " + describeChannels(c) + ": expected R G B or R G B A");
      channels_[kBeauty] = c;
    } else {
      for (int s : {kOldAmbient, kOldDiffuse, kOldSpecular, kOldGroup})
        if (slot_[s] >= 0) ctx.failInput(size_t(slot_[s]), "the old lights' passes need a 'beauty' input to subtract from");
    }
    if (slot_[kCryptomatte] >= 0) {
      ranks_ = cryptomatteRanks(ctx, size_t(slot_[kCryptomatte]), in[size_t(slot_[kCryptomatte])].channels);
      if (ranks_.size() > relight::kMaxRanks)
        ctx.failInput(size_t(slot_[kCryptomatte]), "has " + std::to_string(ranks_.size()) + " ranks: at most " +
                                                       std::to_string(relight::kMaxRanks) + " are read");
      if (uniform_.model || !byId_.empty())
        ctx.fail("materials", "with a 'cryptomatte' input, give 'materials' by name ({\"concrete\": {...}}), the "
                              "Cryptomatte manifest's names");
      if (byName_.empty() && !fit_)
        ctx.fail("materials", "with a 'cryptomatte' input, give at least one material by name, or \"fit\"");
      for (int s : {kId, kCoverage})
        if (slot_[s] >= 0)
          ctx.failInput(size_t(slot_[s]), std::string("give either 'cryptomatte' (materials by coverage) or '") +
                                              kSlots[s] + "', not both");
    }
    // "fit" without ids or Cryptomatte clusters the albedo into materials (relight::clusterByAlbedo).
    clusters_ = fit_ && slot_[kId] < 0 && slot_[kCryptomatte] < 0;
    if (!uniform_.model && !clusters_ && slot_[kId] < 0 && slot_[kCryptomatte] < 0)
      ctx.fail("material", "give a 'material' for every pixel, or an 'id' input (the material.id pass) or a "
                           "'cryptomatte' input to shade per material");
    // Over the union of the inputs' data windows, each input 0 outside its own (compute).
    data_ = dataUnion(in);
    display_ = in[0].display;
    // A bad camera stops the graph here, before any node computes or writes.
    cameraFrom(cameraParam_, display_.width(), display_.height());
    width_ = data_.width();
    height_ = data_.height();
    graph::Layout out{data_, display_, {}};
    hasAmbient_ = false;
    for (const auto& l : lights_) hasAmbient_ = hasAmbient_ || l.light.type == LightType::Ambient;
    auto add = [&](const std::string& layer, std::vector<std::string> chans) {
      for (const auto& c : chans) out.channels.push_back(joinChannelName(layer, c));
    };
    if (slot_[kBeauty] >= 0) add("", channels_[kBeauty]);
    if (hasAmbient_) add("ambient", {"R", "G", "B"});
    add("diffuse", {"R", "G", "B"});
    add("specular", {"R", "G", "B"});
    add("lighting", {"R", "G", "B"});
    if (bounce_) add("indirect", {"R", "G", "B"});
    if (slot_[kOldDirect] >= 0 || split) add("residual", {"R", "G", "B"});
    if (clusters_) add("material", {"id"});  // the clusters the fit shaded, to give as 'id' with a pasted fit
    for (const Light* l : relight::directLights(lights_)) {
      add("diffuse_" + l->name, {"R", "G", "B"});
      add("specular_" + l->name, {"R", "G", "B"});
    }
    channels_out_ = out.channels;
    return out;
  }

  std::vector<graph::ChannelSet> needs(const graph::ChannelSet& demanded, const std::vector<graph::Layout>& in) const override {
    std::vector<graph::ChannelSet> r(in.size());
    if (demanded.empty()) return r;
    bool beauty = false, residual = false;
    for (const auto& c : demanded) {
      beauty = beauty || splitChannelName(c).first.empty();
      residual = residual || splitChannelName(c).first == "residual";
    }
    bool shadows = false;
    for (const auto& l : lights_) shadows = shadows || l.shadows.enabled;
    for (int s = 0; s < kSlotCount; ++s) {
      if (slot_[s] < 0) continue;
      // Depth also places edge pixels whose P is missing.
      // The fit and the removal by relight read the split direct light whatever is asked.
      const bool wanted = s <= kDepth || s == kCoverage || (s >= kBeauty && s <= kOldGroup && beauty) ||
                          (s == kOldDirect && residual) || s == kOldDiffuseDirect || s == kOldSpecularDirect;
      if (wanted) r[size_t(slot_[s])].insert(channels_[s].begin(), channels_[s].end());
      if (s == kCryptomatte)
        for (const auto& rank : ranks_) r[size_t(slot_[s])].insert({rank.id, rank.coverage});
    }
    return r;
  }

  // Screen-space shadows march across the frame and the bounce gathers from all of it; without
  // them a pixel is relit from its own passes alone (an edge pixel without P looks at its eight
  // neighbours, whichever they are).
  // A preview marches once where the node marches more, and shows the last bounce.
  bool hasPreview() const override {
    for (const auto& l : lights_)
      if (l.shadows.enabled && l.shadows.grid > 1) return true;
    return bounce_;
  }

  // The fit's file, where 'fit_file' names one: a run lists it with the files it wrote.
  std::vector<std::string> outputFiles() const override {
    if (fitFile_.empty()) return {};
    return {fitFile_};
  }
  std::string outputFileParameter() const override { return "fit_file"; }

  // A drag's preview computes at the size drawn (the viewer's proxy): what it marches and shades is
  // then the pixels on screen, and the last bounce is sampled to them.
  bool previewsAtAnyFrame() const override { return hasPreview(); }

  bool pointwise() const override {
    for (const auto& l : lights_)
      if (l.shadows.enabled) return false;
    return !bounce_;
  }

  Image compute(graph::ComputeContext& ctx, const std::vector<Image>& given,
                const graph::ChannelSet& demanded) override {
    std::vector<Image> in;  // on one grid; shared buffers, no copy, where the windows agree already
    for (const Image& im : given) in.push_back(im.empty() ? im : conformTo(im, data_));
    const auto input = [&](int s) -> const Image* { return slot_[s] < 0 ? nullptr : &in[size_t(slot_[s])]; };
    relight::Setup setup;
    setup.lights = relight::expandAreaLights(lights_, areaSide(ctx));
    // A drag's preview marches once per pixel and averages a highlight over a coarser footprint
    // (docs/relight.md, "Previews").
    if (ctx.preview) {
      for (auto& l : setup.lights) l.shadows.grid = 1;
      setup.footprintStrata = kPreviewFootprintStrata;
    }
    setup.camera = cameraFor(ctx, input);
    setup.pixelFilter = pixelFilter_;
    relight::Inputs ri = inputPlanes(input);
    setup.shadowFactor = shadowFactor(ri.width, ri.height);
    // A drag's preview marches from one pixel of 2 x 2 at any frame size (docs/relight.md, "Previews").
    if (ctx.preview && shadowFactor_ != 1) setup.shadowFactor = std::max(setup.shadowFactor, kPreviewShadowFactor);
    std::shared_ptr<const std::vector<std::vector<float>>> rankMaterials;  // each rank's material index plane
    // A caller that hands no store (the engine and the viewer always do) keeps nothing past this;
    // the pointer is taken back on the way out, so the caller's context never points at it.
    graph::KeptState ownKept;
    struct Lend {
      graph::ComputeContext& c;
      bool lent;
      ~Lend() {
        if (lent) c.kept = nullptr;
      }
    } lend{ctx, ctx.kept == nullptr};
    if (lend.lent) ctx.kept = &ownKept;
    PhaseClock clock(ctx);
    std::shared_ptr<const relight::FramePlanes> framePlanes;
    if (shadowPlanes_ && anyShadows()) {
      framePlanes = keptShadowGeometry<relight::FramePlanes>(
          ctx, "planes", "shadow_planes_kept", [&] { return relight::fitFramePlanes(ri, setup.camera.frame().position); },
          [](const relight::FramePlanes& f) { return f.bytes(); });
      ri.planes = framePlanes.get();
      ctx.counters["shadow_planes"] = double(framePlanes->planes.size());
      clock.lap("planes_ms");
    }
    std::shared_ptr<const std::vector<float>> chords;
    if (shadowCurvature_ && anyShadows()) {
      chords = keptShadowGeometry<std::vector<float>>(
          ctx, "chords", "shadow_chords_kept", [&] { return relight::convexChords(setup.camera, ri); },
          [](const std::vector<float>& c) { return c.size() * sizeof(float); });
      ri.chords = chords->data();
      clock.lap("chords_ms");
    }
    std::shared_ptr<const relight::Clusters> clusters;
    if (clusters_) {
      clusters = clustersOf(ctx, ri);
      ri.id = clusters->id.data();
    }
    std::vector<std::string> names;  // the Cryptomatte names shaded, in the order of setup.materials
    if (const Image* crypto = input(kCryptomatte)) {
      if (fit_) names = manifestNames(*crypto);
      else
        for (const auto& [name, material] : byName_) names.push_back(name);
      materialsByCoverage(ctx, *crypto, names, ri, rankMaterials);
    }
    clock.lap("cryptomatte_ms");
    std::shared_ptr<const KeptFit> fitted;
    if (fit_) {
      fitted = fitOf(ctx, setup, ri, input, names, clusters.get());
      clock.lap("fit_ms");
    }
    chooseMaterials(ctx, input, setup, fitted.get());
    if (const std::string miss = relight::cameraMismatch(setup.camera, ri.P, data_); !miss.empty()) ctx.warn(miss);
    OutputPlanes planes(size_t(width_) * size_t(height_), demanded);
    relight::Outputs ro = outputPlanes(planes);
    if (planes.any(channels_[kBeauty])) {
      // The kernel writes the beauty's R G B together; a demand for one of them computes all.
      const Image& b = *input(kBeauty);
      for (size_t c = 0; c < channels_[kBeauty].size(); ++c) {
        ri.beauty[c] = b.channel(channels_[kBeauty][c]).data->data();
        ro.beauty[c] = planes.add(channels_[kBeauty][c]);
      }
      for (int s : {kOldAmbient, kOldDiffuse, kOldSpecular, kOldGroup})
        if (slot_[s] >= 0) ri.remove.push_back(rgbPlanes(input(s), s));
    }
    // A drag's preview shows the last full evaluation's bounce where there is one; otherwise the
    // bounce's emitters are the new direct diffuse light, asked for or not.
    const std::shared_ptr<const LastBounce> lastBounce = bounce_ && ctx.preview ? keptLastBounce(ctx) : nullptr;
    if (bounce_ && !lastBounce && !ro.diffuse[0])
      ro.diffuse = {planes.add("diffuse.R"), planes.add("diffuse.G"), planes.add("diffuse.B")};
    clock.lap("setup_ms");
    const size_t n = size_t(width_) * size_t(height_);
    std::shared_ptr<const KeptRemoval> removal;
    if (!replaces_.empty() && ro.beauty[0]) {
      removal = removalOf(ctx, setup, ri, input);
      ri.remove.push_back({removal->planes.data(), removal->planes.data() + n, removal->planes.data() + 2 * n});
      clock.lap("replaces_ms");
    }
    report(ctx, relight::run(setup, ri, ro, ctx.threads), setup);
    clock.lap("direct_ms");
    if (lastBounce) addLastBounce(ctx, *lastBounce, ro, planes, clock);
    else if (bounce_) addBounce(ctx, setup, ri, ro, planes, clock);
    if (removal) boundReplaced(ctx, ro);
    if (const auto residual = planes.rgb("residual"); residual[0]) {
      std::vector<relight::Planes3> rendered;
      if (slot_[kOldDirect] >= 0) rendered.push_back(rgbPlanes(input(kOldDirect), kOldDirect));
      else
        rendered = {rgbPlanes(input(kOldDiffuseDirect), kOldDiffuseDirect),
                    rgbPlanes(input(kOldSpecularDirect), kOldSpecularDirect)};
      addResidual(ctx, setup, ri, rendered, residual);
      clock.lap("residual_ms");
    }
    if (clusters && planes.any({"material.id"})) {
      float* id = planes.add("material.id");
      std::copy(clusters->id.begin(), clusters->id.end(), id);
    }
    Image out(data_, display_);
    out.camera = setup.camera;
    if (const Image* im = input(kN)) out.attributes = im->attributes;
    planes.moveInto(out, channels_out_);
    return out;
  }

 private:
  using InputOf = std::function<const Image*(int slot)>;

  // Each phase's wall time into the node's counters (--stats), to say which phases are serial
  // and where an evaluation goes (docs/performance.md).
  class PhaseClock {
   public:
    explicit PhaseClock(graph::ComputeContext& ctx) : ctx_(ctx), last_(std::chrono::steady_clock::now()) {}
    void lap(const char* phase) {
      const auto now = std::chrono::steady_clock::now();
      ctx_.counters[phase] += std::chrono::duration<double, std::milli>(now - last_).count();
      last_ = now;
    }

   private:
    graph::ComputeContext& ctx_;
    std::chrono::steady_clock::time_point last_;
  };

  // The output planes a run writes: the demanded channels, each a fresh plane (core/plane.h).
  class OutputPlanes {
   public:
    OutputPlanes(size_t pixels, const graph::ChannelSet& demanded) : pixels_(pixels), demanded_(demanded) {}
    // The plane of a channel, made on first asking.
    float* add(const std::string& channel) {
      auto it = planeOf_.find(channel);
      if (it != planeOf_.end()) return it->second;
      buffers_.emplace_back(channel, std::move(*newPlane(pixels_)));  // pages mapped in one go
      return planeOf_[channel] = buffers_.back().second.data();
    }
    // A layer's R G B when any of them is demanded: the kernel writes a layer's three together.
    relight::OutPlanes3 rgb(const std::string& layer) {
      const std::vector<std::string> channels = {joinChannelName(layer, "R"), joinChannelName(layer, "G"),
                                                 joinChannelName(layer, "B")};
      if (!any(channels)) return {};
      return {add(channels[0]), add(channels[1]), add(channels[2])};
    }
    bool any(const std::vector<std::string>& channels) const {
      for (const auto& c : channels)
        if (demanded_.count(c)) return true;
      return false;
    }
    // The planes into `out`, in `order`.
    void moveInto(Image& out, const std::vector<std::string>& order) {
      for (const auto& c : order)
        for (auto& [name, data] : buffers_)
          if (name == c) out.addChannel(name, std::move(data));
    }

   private:
    size_t pixels_;
    const graph::ChannelSet& demanded_;
    std::vector<std::pair<std::string, std::vector<float>>> buffers_;
    std::map<std::string, float*> planeOf_;
  };

  // The residual (docs/relight.md, "The residual"): the old lights relit as the new ones are, their
  // diffuse and specular light less the render's own direct light of them, per pixel and channel.
  // Where the passes, the materials and the relight's shadows explain the render, it is near 0;
  // where it is not, the relight of a new light will be wrong there too.
  void addResidual(graph::ComputeContext& ctx, const relight::Setup& setup, const relight::Inputs& ri,
                   const std::vector<relight::Planes3>& rendered, const relight::OutPlanes3& residual) const {
    // It depends on the passes, the materials, the camera and the old lights, never on the new
    // ones: a light's drag in prism view relights the old lights once, not on every move.
    uint64_t key = graph::hashText(std::to_string(residualParams_) + (ctx.preview ? "p" : "f"));
    for (int s = 0; s < kSlotCount; ++s)
      if (slot_[s] >= 0 && (s < kBeauty || s >= kOldDirect))
        key = graph::hashText(std::to_string(ctx.inputHashes.at(size_t(slot_[s]))) + '\0', key);
    key = framed(key);
    const size_t n = size_t(width_) * size_t(height_);
    bool made = false;
    const auto kept = ctx.kept->get<KeptResidual>(
        "relight.residual", key, [&] { return residualOf(ctx, setup, ri, rendered); },
        [](const KeptResidual& r) { return r.planes.size() * sizeof(float); }, &made);
    ctx.counters["residual_kept"] = made ? 0 : 1;
    ctx.counters["residual_permille"] = kept->permille;
    if (kept->permille >= 500.0)
      ctx.warn("the old lights, relit, leave " + std::to_string(int(kept->permille)) + " permille of the render's "
               "direct light unexplained (the residual layer shows where): check that 'old_lights' are the lights the "
               "render was made with, their energy and their places");
    copyPlanes(n, [&](int c, size_t i) { residual[size_t(c)][i] = kept->planes[size_t(c) * n + i]; });
  }

  // The residual's three planes, one after another, and its figure for --stats: both depend on
  // what the residual's key names alone, so both are kept.
  struct KeptResidual {
    std::vector<float> planes;
    double permille = 0;  // the frame's RMS residual as a fraction of the render's direct light
  };

  // What relights the render's own lights as the new ones are relit (the same materials, camera,
  // shadow marches, area samples and pixel filter; a drag's preview marching once), with no beauty.
  std::pair<relight::Setup, relight::Inputs> relightingOldLights(const graph::ComputeContext& ctx,
                                                                 const relight::Setup& setup,
                                                                 const relight::Inputs& ri) const {
    std::pair<relight::Setup, relight::Inputs> r{setup, ri};
    r.first.lights = relight::expandAreaLights(oldLights_, areaSide(ctx));
    if (ctx.preview)
      for (auto& l : r.first.lights) l.shadows.grid = 1;
    r.second.beauty = {};
    r.second.remove.clear();
    return r;
  }

  // The old lights relit, less the sum of `rendered`.
  KeptResidual residualOf(const graph::ComputeContext& ctx, const relight::Setup& setup, const relight::Inputs& ri,
                          const std::vector<relight::Planes3>& rendered) const {
    const auto [old, in] = relightingOldLights(ctx, setup, ri);
    const size_t n = size_t(width_) * size_t(height_);
    std::vector<std::vector<float>> diffuse(3), specular(3);
    relight::Outputs out;
    for (int c = 0; c < 3; ++c) {
      diffuse[size_t(c)] = std::move(*newPlane(n));
      specular[size_t(c)] = std::move(*newPlane(n));
      out.diffuse[size_t(c)] = diffuse[size_t(c)].data();
      out.specular[size_t(c)] = specular[size_t(c)].data();
    }
    relight::run(old, in, out, ctx.threads);
    KeptResidual r;
    r.planes.resize(3 * n);
    double squared = 0;
    double renderedSquared = 0;
    for (size_t c = 0; c < 3; ++c) {
      for (size_t i = 0; i < n; ++i) {
        float given = 0.0f;
        for (const auto& part : rendered) given += part[c][i];
        const float residual = diffuse[c][i] + specular[c][i] - given;
        r.planes[c * n + i] = residual;
        if (std::isfinite(residual) && std::isfinite(given)) {
          squared += double(residual) * residual;
          renderedSquared += double(given) * given;
        }
      }
    }
    r.permille = renderedSquared > 0 ? 1000.0 * std::sqrt(squared / renderedSquared) : 0.0;
    return r;
  }

  // The camera: the parameter first (files without one, such as Blender's), else a header's.
  Camera cameraFor(const graph::ComputeContext& ctx, const InputOf& input) const {
    std::optional<Camera> cam = cameraFrom(cameraParam_, display_.width(), display_.height());
    if (!cam)
      for (int s : {kP, kN, kAlbedo, kId, kDepth})
        if (const Image* im = input(s); im && im->camera && !cam) cam = im->camera;
    if (!cam)
      ctx.fail("camera", "the inputs carry no camera in their header; give one as "
                         "{\"from\": [x, y, z], \"to\": [x, y, z], \"up\": [0, 1, 0], \"fov\": degrees}");
    // A camera rendered at another resolution sees the same frame; only the pixel grid differs.
    cam->width = display_.width();
    cam->height = display_.height();
    return *cam;
  }

  // The materials: one for every pixel, a list by id, the header's with overrides by name, or the
  // fit's (by id, or by the Cryptomatte names in the order materialsByCoverage numbered them).
  void chooseMaterials(const graph::ComputeContext& ctx, const InputOf& input, relight::Setup& setup,
                       const KeptFit* fitted) const {
    auto use = [&](const relight::MaterialInfo& m) {
      setup.materials.push_back(m.model);
      setup.reflections.push_back(m.reflection);
    };
    if (uniform_.model) return use(uniform_);
    setup.perId = true;
    if (fitted) {
      for (const auto& f : fitted->materials) use(relight::parseMaterial(f.material(), where_, "the fit", true));
      return;
    }
    if (slot_[kCryptomatte] >= 0) {  // by name, in name order: materialsByCoverage maps the ids
      for (const auto& [name, m] : byName_) use(m);
      return;
    }
    if (!byId_.empty()) {
      for (const auto& m : byId_) use(m);
      return;
    }
    const std::string header = relight::headerMaterials({input(kId), input(kN), input(kP), input(kAlbedo)});
    if (header.empty())
      ctx.fail("materials", std::string("the inputs' header has no ") + header::kMaterials +
                                "; give 'material' (one for every pixel) or 'materials' (an array by id)");
    const auto parsed = relight::parseHeaderMaterials(header, where_);
    for (const auto& [name, material] : byName_) {
      bool found = false;
      for (const auto& m : parsed) found = found || m.name == name;
      if (!found) {
        std::string names;
        for (const auto& m : parsed) names += (names.empty() ? "" : ", ") + m.name;
        ctx.fail("parameter 'materials'." + name + ": no material of that name in the header (it has: " + names + ")");
      }
    }
    for (const auto& m : parsed) {
      auto it = byName_.find(m.name);
      use(it != byName_.end() ? it->second : m);
    }
  }

  // Each rank's material index plane, from the Cryptomatte ids through the header's manifest: a
  // name with no entry in 'materials' gets an index past them (counted as unknown and warned).
  void materialsByCoverage(graph::ComputeContext& ctx, const Image& crypto, const std::vector<std::string>& names,
                           relight::Inputs& ri, std::shared_ptr<const std::vector<std::vector<float>>>& planes) const {
    // The decode depends on the Cryptomatte layer and the names shaded, in their order, and on
    // nothing a light edit changes: kept.
    uint64_t key = graph::hashText(std::to_string(ctx.inputHashes.at(size_t(slot_[kCryptomatte]))));
    for (const auto& name : names) key = graph::hashText(name + '\0', key);
    using Decoded = std::vector<std::vector<float>>;
    planes = ctx.kept->get<Decoded>(
        "relight.cryptomatte", framed(key),
        [&] {
          const cryptomatte::Manifest m = cryptomatte::findManifest(crypto.attributes, where_, "input 'cryptomatte'");
          std::map<uint32_t, float> indexOf;
          for (const auto& [id, name] : m.nameOf) indexOf[id] = float(names.size());
          float index = 0.0f;
          for (const auto& name : names) {
            const uint32_t id = cryptomatte::idOfName(m, name, where_, "parameter 'materials'." + clipInput(name));
            indexOf[id] = index++;
          }
          const size_t n = size_t(width_) * size_t(height_);
          Decoded decoded;
          decoded.reserve(ranks_.size());
          for (const auto& rank : ranks_)
            decoded.push_back(cryptomatte::indexPlane(crypto.channel(rank.id).data->data(), n, indexOf, -1.0f));
          return decoded;
        },
        [](const Decoded& d) {
          size_t bytes = 0;
          for (const auto& p : d) bytes += p.size() * sizeof(float);
          return bytes;
        });
    for (size_t r = 0; r < ranks_.size(); ++r)
      ri.ranks.push_back({(*planes)[r].data(), crypto.channel(ranks_[r].coverage).data->data()});
  }

  // The Cryptomatte manifest's names, each once, in name order: what "fit" fits by coverage.
  std::vector<std::string> manifestNames(const Image& crypto) const {
    const cryptomatte::Manifest m = cryptomatte::findManifest(crypto.attributes, where_, "input 'cryptomatte'");
    std::set<std::string> names;
    for (const auto& [id, name] : m.nameOf) names.insert(name);
    return {names.begin(), names.end()};
  }

  // What the fit keeps across evaluations (it depends on the passes and the old lights alone).
  struct KeptFit {
    std::vector<relight::FittedMaterial> materials;
    bool byId = false;  // the materials are by id (index = id), else by Cryptomatte name
  };

  // The materials fitted to the render's own lights (docs/relight.md, "Materials fitted from the
  // render"), made once for the passes and the old lights, written to 'fit_file' when made.
  // The albedo's clusters, made once for the albedo and the normals.
  std::shared_ptr<const relight::Clusters> clustersOf(graph::ComputeContext& ctx, const relight::Inputs& ri) const {
    uint64_t key = graph::hashText("clusters");
    for (int s : {kN, kAlbedo}) key = graph::hashText(std::to_string(ctx.inputHashes.at(size_t(slot_[s]))), key);
    const auto kept = ctx.kept->get<relight::Clusters>(
        "relight.clusters", framed(key), [&] { return relight::clusterByAlbedo(ri); },
        [](const relight::Clusters& c) { return c.id.size() * sizeof(float); });
    ctx.counters["fit_clusters"] = double(kept->albedo.size());
    return kept;
  }

  std::shared_ptr<const KeptFit> fitOf(graph::ComputeContext& ctx, const relight::Setup& setup,
                                       const relight::Inputs& ri, const InputOf& input,
                                       const std::vector<std::string>& cryptoNames,
                                       const relight::Clusters* clusters) const {
    const uint64_t key =
        withInputs(ctx, graph::hashText(std::to_string(residualParams_) + (ctx.preview ? "p" : "f") + "fit"),
                   {kN, kP, kAlbedo, kId, kDepth, kCryptomatte, kOldDiffuseDirect, kOldSpecularDirect});
    bool made = false;
    const auto kept = ctx.kept->get<KeptFit>(
        "relight.fit", key,
        [&] {
          const size_t n = size_t(width_) * size_t(height_);
          // Each pixel fitted as one material: its id, or a Cryptomatte rank that covers it alone.
          std::vector<float> materialOf(n, -1.0f);
          std::vector<std::string> names;
          KeptFit f;
          f.byId = ri.ranks.empty();
          if (!f.byId) {
            names = cryptoNames;
            const auto& first = ri.ranks[0];
            for (size_t i = 0; i < n; ++i)
              if (first.coverage[i] >= 0.99f && first.material[i] >= 0.0f && first.material[i] < float(names.size()))
                materialOf[i] = first.material[i];
          } else {
            float top = -1.0f;
            std::set<float> seen;
            for (size_t i = 0; i < n; ++i)
              if (std::isfinite(ri.id[i]) && ri.id[i] >= 0.0f) {
                materialOf[i] = std::floor(ri.id[i] + 0.5f);
                top = std::max(top, materialOf[i]);
                if (seen.size() < 2) seen.insert(materialOf[i]);
              }
            const std::string input = clusters ? "the albedo's clusters" : "input 'id'";
            if (top < 0.0f)
              ctx.fail("materials", "\"fit\" found no pixel with a material id of 0 or more in " + input +
                                        " (negative is background): nothing to fit");
            if (top >= float(kMostFittedIds))
              ctx.fail("materials", "\"fit\" fits one material per id, ids 0 to " + std::to_string(kMostFittedIds - 1) +
                                        "; " + input + " holds " + describeJson(nlohmann::json(top)) +
                                        " (Blender's pass indices are small numbers: is this the material index?)");
            if (seen.size() == 1 && !clusters)
              ctx.warn("every surface pixel has material id " + describeJson(nlohmann::json(*seen.begin())) +
                       ": \"fit\" fits one material for the whole frame (Blender gives every material pass index 0 "
                       "unless set: give each its own, or a 'cryptomatte' input, or no 'id' to cluster the albedo)");
            for (int k = 0; k <= int(top); ++k) names.push_back(std::to_string(k));
          }
          const relight::Setup base = relightingOldLights(ctx, setup, ri).first;
          const relight::FitTargets targets{rgbPlanes(input(kOldDiffuseDirect), kOldDiffuseDirect),
                                            rgbPlanes(input(kOldSpecularDirect), kOldSpecularDirect)};
          f.materials = relight::fitMaterials(base, ri, materialOf, names, targets, ctx.threads);
          return f;
        },
        [](const KeptFit& f) { return f.materials.size() * sizeof(relight::FittedMaterial); }, &made);
    double squared = 0, pixels = 0, fittedCount = 0, unconstrained = 0, unfitted = 0;
    std::string weak, none;
    // Names from a Cryptomatte manifest are the file's text: quoted, escaped and clipped.
    const auto named = [&](const relight::FittedMaterial& m) {
      return kept->byId ? "id " + m.name : describeJson(nlohmann::json(clipInput(m.name)));
    };
    for (const auto& m : kept->materials) {
      if (!m.pixels && !m.distrusted) continue;  // no pixel of it in the frame
      if (!m.pixels) {
        ++unfitted;
        none += (none.empty() ? "" : ", ") + named(m);
        continue;
      }
      ++fittedCount;
      squared += m.residual * m.residual * double(m.pixels);
      pixels += double(m.pixels);
      if (!m.constrained) {
        ++unconstrained;
        weak += (weak.empty() ? "" : ", ") + named(m);
      }
    }
    ctx.counters["fit_materials"] = fittedCount;
    ctx.counters["fit_unconstrained"] = unconstrained;
    ctx.counters["fit_unfitted"] = unfitted;
    ctx.counters["fit_residual_permille"] = pixels > 0 ? 1000.0 * std::sqrt(squared / pixels) : 0.0;
    ctx.counters["fit_kept"] = made ? 0 : 1;
    if (!weak.empty())
      ctx.warn("materials fitted from too little of their highlights to say their roughness: " + weak +
               " (fewer than " + std::to_string(relight::kFewestFitted) + " pixels to fit, or the fit leaves more than "
               "half of their glossy light's energy unexplained: the render's lights hardly reach them, or reach them "
               "past what the screen-space shadows see; docs/relight.md, \"Materials fitted from the render\")");
    if (!none.empty())
      ctx.warn("materials not fitted, their base colour from the albedo and Blender's default roughness 0.5: " + none +
               " (the relight's diffuse light differs from the render's by more than half at every pixel of them: "
               "check that 'old_lights' are the render's lights, their energy and their places)");
    // Every run writes it, made now or kept from an evaluation before (prism view's, Python's).
    if (!fitFile_.empty() && ctx.writesFiles) {
      writeFit(*kept, clusters);
      ctx.counters["files_written"] = 1;
    }
    return kept;
  }

  // The fit as a file: "materials" pastes into a relight's 'materials' as it is; "fit" says how
  // well each material's fit explains the render.
  void writeFit(const KeptFit& f, const relight::Clusters* clusters) const {
    nlohmann::json materials = f.byId ? nlohmann::json::array() : nlohmann::json::object();
    nlohmann::json report = nlohmann::json::object();
    for (const auto& m : f.materials) {
      if (f.byId) materials.push_back(m.material());
      else materials[m.name] = m.material();
      if (m.pixels)
        report[m.name] = {{"pixels", m.pixels},
                          {"distrusted_pixels", m.distrusted},
                          {"residual", m.residual},
                          {"glossy_residual", m.glossyResidual},
                          {"constrained", m.constrained},
                          {"metal", m.metal}};
    }
    nlohmann::json doc = {
        {"comment", "prism relight's fit of each material to the render's own lights (docs/relight.md, \"Materials "
                    "fitted from the render\"): 'materials' is what a relight's 'materials' takes; 'fit' gives each "
                    "material's pixels and the share of its direct light (RMS) the fit leaves unexplained"},
        {"materials", materials},
        {"fit", report}};
    if (clusters) {
      // Without ids the materials are the albedo's clusters: their ids are the node's material.id
      // layer, which a pasted fit needs as its 'id' input.
      nlohmann::json c = nlohmann::json::array();
      for (size_t k = 0; k < clusters->albedo.size(); ++k)
        c.push_back({{"id", k},
                     {"albedo", {clusters->albedo[k].x, clusters->albedo[k].y, clusters->albedo[k].z}},
                     {"pixels", clusters->pixels[k]}});
      doc["clusters"] = c;
    }
    writeTextAtomically(fitFile_, doc.dump(1) + "\n");
  }

  // What taking the 'replaces' lights out of the beauty subtracts, made once for the passes and
  // the old lights (docs/relight.md, "Renders without light groups").
  struct KeptRemoval {
    std::vector<float> planes;  // R, G, B: direct diffuse, direct glossy and their bounce
    size_t diffuseBounded = 0, glossyBounded = 0, glossyUnplaced = 0;
  };

  std::shared_ptr<const KeptRemoval> removalOf(graph::ComputeContext& ctx, const relight::Setup& setup,
                                               const relight::Inputs& ri, const InputOf& input) const {
    // Every parameter but the new lights (the old ones, 'replaces', the materials, the bounce's
    // settings), whether it is a preview, and the frame (which the bounce's factor follows).
    const uint64_t key = framed(withInputs(
        ctx, graph::hashText(std::to_string(unlitParams_) + (ctx.preview ? "p" : "f")),
        {kN, kP, kAlbedo, kId, kDepth, kCoverage, kCryptomatte, kOldDiffuseDirect, kOldSpecularDirect}));
    // The materials are the fit's or the parameters', both in the key already.
    bool made = false;
    const auto kept = ctx.kept->get<KeptRemoval>(
        "relight.replaces", key, [&] { return removalPlanes(ctx, setup, ri, input); },
        [](const KeptRemoval& r) { return r.planes.size() * sizeof(float); }, &made);
    ctx.counters["replaces_kept"] = made ? 0 : 1;
    ctx.counters["replaces_diffuse_bounded_pixels"] = double(kept->diffuseBounded);
    ctx.counters["replaces_glossy_bounded_pixels"] = double(kept->glossyBounded);
    ctx.counters["replaces_glossy_unplaced_pixels"] = double(kept->glossyUnplaced);
    if (kept->glossyUnplaced)
      ctx.warn(std::to_string(kept->glossyUnplaced) + " pixels hold glossy light of the render that no old light's "
               "relight places there: kept in the beauty, since nothing says it is the replaced lights' (a highlight "
               "left where the new lights may make none; docs/relight.md, \"Renders without light groups\")");
    return kept;
  }

  // Per pixel and channel, with D and S the render's direct diffuse and glossy light, d_l and s_l
  // each old light's relight, R the replaced lights:
  //   diffuse: min(sum_R d_l, D sum_R d_l / sum d_l), never more than the relight, nor more than
  //            the replaced lights' share of what the render holds (a light the relight sees but
  //            something off screen hid takes its share of nothing);
  //   glossy:  sum_R s_l + (S − sum s_l) sum_R s_l^2 / sum s_l^2, clamped to [0, S]: the render's
  //            highlights, where the relight places them slightly off, are the lights' whose
  //            relight is brightest there;
  // and, with the bounce, the replaced lights' bounce from their bounded diffuse light.
  KeptRemoval removalPlanes(graph::ComputeContext& ctx, const relight::Setup& setup, const relight::Inputs& ri,
                            const InputOf& input) const {
    const size_t n = size_t(width_) * size_t(height_);
    const auto [old, in] = relightingOldLights(ctx, setup, ri);
    const auto direct = relight::directLights(oldLights_);
    std::vector<std::vector<float>> buffers(6 * direct.size());
    relight::Outputs out;
    for (size_t l = 0; l < direct.size(); ++l) {
      relight::OutPlanes3 d{}, sp{};
      for (size_t c = 0; c < 3; ++c) {
        buffers[6 * l + c] = std::move(*newPlane(n));
        buffers[6 * l + 3 + c] = std::move(*newPlane(n));
        d[c] = buffers[6 * l + c].data();
        sp[c] = buffers[6 * l + 3 + c].data();
      }
      out.lightDiffuse.push_back(d);
      out.lightSpecular.push_back(sp);
    }
    relight::run(old, in, out, ctx.threads);
    std::vector<bool> replaced(direct.size());
    bool every = true;
    for (size_t l = 0; l < direct.size(); ++l) {
      replaced[l] = std::find(replaces_.begin(), replaces_.end(), direct[l]->name) != replaces_.end();
      every = every && replaced[l];
    }
    const relight::Planes3 D = rgbPlanes(input(kOldDiffuseDirect), kOldDiffuseDirect);
    const relight::Planes3 S = rgbPlanes(input(kOldSpecularDirect), kOldSpecularDirect);
    KeptRemoval r;
    r.planes.assign(3 * n, 0.0f);
    std::vector<float> emitted(3 * n, 0.0f);
    // A render's glossy light below this (radiance) is noise, not a highlight to place.
    constexpr float kVisibleGlossy = 1e-3f;
    for (size_t i = 0; i < n; ++i) {
      bool diffuseBounded = false, glossyBounded = false, unplaced = false;
      for (size_t c = 0; c < 3; ++c) {
        double all = 0, mine = 0, allS = 0, mineS = 0, all2 = 0, mine2 = 0;
        for (size_t l = 0; l < direct.size(); ++l) {
          const double d = out.lightDiffuse[l][c][i], s = out.lightSpecular[l][c][i];
          all += d;
          allS += s;
          all2 += s * s;
          if (replaced[l]) {
            mine += d;
            mineS += s;
            mine2 += s * s;
          }
        }
        const double rendered = std::isfinite(D[c][i]) ? std::max(0.0f, D[c][i]) : 0.0;
        const double renderedS = std::isfinite(S[c][i]) ? std::max(0.0f, S[c][i]) : 0.0;
        if (every) {  // every light of the render replaced: all its direct light is theirs
          r.planes[c * n + i] = float(rendered + renderedS);
          emitted[c * n + i] = float(rendered);
          continue;
        }
        const double share = all > 0 ? rendered * mine / all : 0.0;
        const double diffuse = std::min(mine, share);
        diffuseBounded = diffuseBounded || mine > share * 1.001 + 1e-6;
        double glossy = mineS + (all2 > 0 ? (renderedS - allS) * mine2 / all2 : 0.0);
        if (glossy < 0 || glossy > renderedS) {
          glossyBounded = glossyBounded || glossy < -1e-6 || glossy > renderedS * 1.001 + 1e-6;
          glossy = std::clamp(glossy, 0.0, renderedS);
        }
        unplaced = unplaced || (all2 == 0 && renderedS > kVisibleGlossy);
        r.planes[c * n + i] = float(diffuse + glossy);
        emitted[c * n + i] = float(diffuse);
      }
      r.diffuseBounded += diffuseBounded;
      r.glossyBounded += glossyBounded;
      r.glossyUnplaced += unplaced;
    }
    if (bounce_) {
      relight::Setup lit = old;
      std::vector<relight::RelightLight> mine;
      for (const auto& l : oldLights_)
        if (std::find(replaces_.begin(), replaces_.end(), l.light.name) != replaces_.end()) mine.push_back(l);
      lit.lights = relight::expandAreaLights(mine, areaSide(ctx));
      std::vector<float> indirect(3 * n, 0.0f);
      const relight::OutPlanes3 into{indirect.data(), indirect.data() + n, indirect.data() + 2 * n};
      const relight::Planes3 from{emitted.data(), emitted.data() + n, emitted.data() + 2 * n};
      const auto geometry = keptGeometry(ctx, setup, ri, nullptr);
      relight::addScreenSpaceBounce(lit, in, geometry->bounce, from, into, bounceSpecular_, cut_, ctx.threads,
                                    bounceFactor());
      for (size_t i = 0; i < 3 * n; ++i) r.planes[i] += indirect[i];
    }
    return r;
  }

  // A beauty the replaced lights' bounce took below 0 (it is the relight's, not the render's
  // indirect light, which the passes give no way to bound) is set to 0 and counted.
  void boundReplaced(graph::ComputeContext& ctx, const relight::Outputs& ro) const {
    const size_t n = size_t(width_) * size_t(height_);
    size_t negative = 0;
    for (size_t i = 0; i < n; ++i) {
      bool below = false;
      for (size_t c = 0; c < 3; ++c)
        if (ro.beauty[c][i] < 0.0f) {
          // A beauty and its passes, each summed over the samples in float, differ by rounding.
          below = below || ro.beauty[c][i] < -1e-5f;
          ro.beauty[c][i] = 0.0f;
        }
      negative += below;
    }
    ctx.counters["replaces_negative_pixels"] = double(negative);
    if (negative)
      ctx.warn(std::to_string(negative) + " pixels of the beauty went below 0 with the replaced lights taken out "
               "(their bounce, as the relight makes it, exceeds what the render holds there); set to 0");
  }

  bool anyShadows() const {
    for (const auto* lights : {&lights_, &oldLights_})
      for (const auto& l : *lights)
        if (l.shadows.enabled) return true;
    return false;
  }

  // What the screen-space shadows take from the frame (its planes, its chords): made from N, P and
  // the camera alone, so kept across light edits; `counter` says whether it was.
  template <class T>
  std::shared_ptr<const T> keptShadowGeometry(graph::ComputeContext& ctx, const std::string& what, const char* counter,
                                              const std::function<T()>& make,
                                              const std::function<size_t(const T&)>& bytes) const {
    bool made = false;
    auto kept = ctx.kept->get<T>("relight." + what, framed(withInputs(ctx, cameraKey(ctx, what), {kN, kP})), make,
                                 bytes, &made);
    ctx.counters[counter] = made ? 0.0 : 1.0;
    return kept;
  }

  // The bounce's kept geometry: its ground plane, emitters and their tree.
  std::shared_ptr<const KeptGeometry> keptGeometry(graph::ComputeContext& ctx, const relight::Setup& setup,
                                                   const relight::Inputs& ri, bool* made) const {
    return ctx.kept->get<KeptGeometry>(
        "relight.bounce", geometryKey(ctx),
        [&] {
          KeptGeometry g;
          std::optional<relight::GroundPlane> ground;
          if (ground_) ground = relight::fitGroundPlane(ri, setup.camera.frame().position);
          g.bounce = relight::bounceGeometry(setup, ri, ground ? &*ground : nullptr);
          return g;
        },
        [](const KeptGeometry& g) { return g.bounce.bytes(); }, made);
  }

  // From the frame's size where 'bounce_resolution' is 0: the largest factor that leaves at least
  // kFewestGathers gathers, so a frame costs about what 128 x 128 pixels cost at full resolution
  // (192 x 128 gathers at every pixel, 320 x 240 at one of 2 x 2, 640 x 480 and 1920 x 1080 at one
  // of 4 x 4). At 320 x 240 the 2 x 2 gathers add 0.003-0.004 of doing nothing's error to the
  // family's relights and halve the bounce (docs/relight.md, "The bounce at a reduced resolution").
  static constexpr double kFewestGathers = 16384.0;
  // A preview's footprint strata a side (Setup::footprintStrata): a quarter of the evaluations.
  static constexpr int kPreviewFootprintStrata = 3;
  // A preview's shadows: marched from one pixel of every n x n (Setup::shadowFactor), unless the
  // node asks every pixel to march ('shadow_resolution' 1).
  static constexpr int kPreviewShadowFactor = 2;
  // An area light's samples a side: a drag's preview shades and marches a quarter of them.
  static int areaSide(const graph::ComputeContext& ctx) { return ctx.preview ? relight::kPreviewAreaSide : relight::kAreaSide; }
  // From the frame's size where 'shadow_resolution' is 0: the largest factor whose marched centres
  // are at least those of a 640 x 360 frame, every pixel of it (1280 x 720 and 1920 x 1080 march one
  // of 2 x 2, 3840 x 2160 one of 4 x 4; below 1280 x 720 every pixel marches).
  static constexpr double kFewestShadowCentres = 640.0 * 360.0;
  int shadowFactor(int width, int height) const {
    return shadowFactor_ != 0 ? shadowFactor_ : largestFactorLeaving(double(width) * double(height), kFewestShadowCentres);
  }
  int bounceFactor() const {
    return factor_ != 0 ? factor_ : largestFactorLeaving(double(width_) * double(height_), kFewestGathers);
  }
  // The largest of 4, 2 and 1 whose one pixel of n x n still leaves `fewest` of them.
  static int largestFactorLeaving(double pixels, double fewest) {
    return pixels / 16.0 >= fewest ? 4 : pixels / 4.0 >= fewest ? 2 : 1;
  }

  // The last full evaluation's bounce, for a drag's preview: the node's own, on this scene.
  uint64_t lastBounceKey(const graph::ComputeContext& ctx) const {
    return graph::hashText(where_ + '\0' + std::to_string(unlitParams_), sceneKey(ctx));
  }
  std::shared_ptr<const LastBounce> keptLastBounce(graph::ComputeContext& ctx) const {
    auto last = ctx.kept->find<LastBounce>("relight.last_bounce", lastBounceKey(ctx));
    return last && last->planes.size() == 3 * size_t(last->width) * size_t(last->height) ? last : nullptr;
  }

  // A drag's preview: the last bounce into the lighting, the beauty and the indirect layer where it
  // is asked for, sampled where the preview computes at the size drawn (the pixel under each
  // centre). Straight into those planes: at 1080p each plane more is 8 MB of first touches.
  void addLastBounce(graph::ComputeContext& ctx, const LastBounce& last, const relight::Outputs& ro,
                     OutputPlanes& planes, PhaseClock& clock) const {
    const relight::OutPlanes3 indirect = planes.rgb("indirect");
    const size_t m = size_t(last.width) * size_t(last.height);
    std::vector<size_t> column(static_cast<size_t>(width_));
    for (int x = 0; x < width_; ++x) column[size_t(x)] = size_t((double(x) + 0.5) * last.width / width_);
    tbb::parallel_for(tbb::blocked_range<int>(0, height_, 8), [&](const tbb::blocked_range<int>& rows) {
      for (int y = rows.begin(); y < rows.end(); ++y) {
        const size_t from = size_t((double(y) + 0.5) * last.height / height_) * size_t(last.width);
        const size_t to = size_t(y) * size_t(width_);
        for (int c = 0; c < 3; ++c) {
          const float* bounce = last.planes.data() + size_t(c) * m + from;
          for (float* plane : {ro.lighting[c], ro.beauty[c], indirect[c]})
            if (plane)
              for (size_t x = 0; x < size_t(width_); ++x) plane[to + x] += bounce[column[x]];
        }
      }
    });
    ctx.counters["preview_bounce_kept"] = 1;
    clock.lap("bounce_ms");
  }

  // One screen-space diffuse bounce of the new lights into `indirect`, the lighting and the beauty.
  void addBounce(graph::ComputeContext& ctx, const relight::Setup& setup, const relight::Inputs& ri,
                 const relight::Outputs& ro, OutputPlanes& planes, PhaseClock& clock) const {
    const size_t n = size_t(width_) * size_t(height_);
    // Into the indirect layer's own planes (fresh, so zero) where it is asked for, else scratch.
    relight::OutPlanes3 indirect = planes.rgb("indirect");
    std::vector<float> scratch;
    if (!indirect[0]) {
      scratch.assign(3 * n, 0.0f);
      indirect = {scratch.data(), scratch.data() + n, scratch.data() + 2 * n};
    }
    auto addIndirect = [&] {
      tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 16384), [&](const tbb::blocked_range<size_t>& r) {
        for (int c = 0; c < 3; ++c)
          for (float* plane : {ro.lighting[c], ro.beauty[c]})
            if (plane)
              for (size_t i = r.begin(); i < r.end(); ++i) plane[i] += indirect[c][i];
      });
    };
    const uint64_t lastKey = lastBounceKey(ctx);
    const relight::Planes3 emitted{ro.diffuse[0], ro.diffuse[1], ro.diffuse[2]};
    bool made = false;
    const auto geometry = keptGeometry(ctx, setup, ri, &made);
    ctx.counters["kept_geometry_reused"] = made ? 0.0 : 1.0;
    clock.lap("bounce_geometry_ms");
    if (ground_) {
      if (!geometry->bounce.ground)
        ctx.warn("parameter 'ground': no plane holds a tenth of the visible surface pixels; the bounce gathers from "
                 "the frame alone");
      else
        ctx.counters["ground_pixels"] = double(geometry->bounce.ground->pixels);
    }
    const int factor = bounceFactor();
    const relight::BounceCounts counts = relight::addScreenSpaceBounce(setup, ri, geometry->bounce, emitted, indirect,
                                                                       bounceSpecular_, cut_, ctx.threads, factor);
    ctx.counters["bounce_resolution"] = factor;
    if (factor > 1) {
      ctx.counters["bounce_gathered_alone"] = double(counts.gatheredAlone);
      ctx.counters["bounce_blocks_interpolated"] = double(counts.interpolated);
    }
    clock.lap("bounce_ms");
    if (counts.receivers) ctx.counters["bounce_emitters_per_pixel"] = counts.clusters / double(counts.receivers);
    ctx.counters["bounce_emitters"] = double(counts.emitters);
    if (ground_) ctx.counters["ground_emitters"] = double(counts.groundEmitters);
    if (!ctx.preview) {
      LastBounce last{width_, height_, std::vector<float>(3 * n)};
      copyPlanes(n, [&](int c, size_t i) { last.planes[size_t(c) * n + i] = indirect[c][i]; });
      ctx.kept->put("relight.last_bounce", lastKey, std::move(last), 3 * n * sizeof(float));
    }
    addIndirect();
    clock.lap("bounce_sum_ms");  // kept for the drags to come, and added into the lighting and beauty
  }

  // Three planes' worth of copying, in parallel: 24 MB at 1080p on every evaluation, which alone
  // would be a twentieth of an evaluation on 16 cores (docs/performance.md).
  template <class Copy>
  static void copyPlanes(size_t n, const Copy& copy) {
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 65536), [&](const tbb::blocked_range<size_t>& r) {
      for (int c = 0; c < 3; ++c)
        for (size_t i = r.begin(); i < r.end(); ++i) copy(c, i);
    });
  }

  // What the bounce keeps across evaluations: its ground plane, emitters and their tree, none of
  // which the lights change.
  struct KeptGeometry {
    relight::BounceGeometry bounce;
  };
  // The last full evaluation's bounce and the frame it was computed over.
  struct LastBounce {
    int width = 0, height = 0;
    std::vector<float> planes;
  };
  // The geometry derives from N, P, albedo and depth (which of the ground's patches the frame
  // shows), the camera and the ground's setting: an edit of anything else, the lights above all,
  // keeps it. The scene's key leaves the frame out: a preview at the size drawn has the inputs'
  // hashes of the full frame.
  uint64_t sceneKey(const graph::ComputeContext& ctx) const {
    return withInputs(ctx, cameraKey(ctx, ground_ ? "ground" : ""), {kN, kP, kAlbedo, kDepth});
  }
  uint64_t geometryKey(const graph::ComputeContext& ctx) const { return framed(sceneKey(ctx)); }
  // `what` and where the camera comes from: the parameter, or where it gives none, the inputs whose
  // headers cameraFor() reads it from (an albedo's header camera changed is another camera).
  uint64_t cameraKey(const graph::ComputeContext& ctx, const std::string& what) const {
    const uint64_t key = graph::hashText(cameraParam_.dump() + what);
    if (cameraFrom(cameraParam_, display_.width(), display_.height())) return key;
    return withInputs(ctx, key, {kP, kN, kAlbedo, kId, kDepth});
  }
  // `key` for the planes of this node's frame: a preview at the size drawn (graph::reframe) has the
  // full frame's input hashes, and what holds planes must not meet the other frame's.
  uint64_t framed(uint64_t key) const {
    return graph::hashText(std::to_string(data_.x0) + "," + std::to_string(data_.y0) + "," + std::to_string(width_) +
                               "," + std::to_string(height_),
                           key);
  }

  // `key` followed by the hash of what each of `slots` reads ("-" for an absent input): a kept
  // value's key names the inputs it derives from.
  uint64_t withInputs(const graph::ComputeContext& ctx, uint64_t key, std::initializer_list<int> slots) const {
    for (int s : slots)
      key = graph::hashText(slot_[s] < 0 ? "-" : std::to_string(ctx.inputHashes.at(size_t(slot_[s]))), key);
    return key;
  }

  relight::Planes3 rgbPlanes(const Image* image, int s) const {
    relight::Planes3 p{};
    if (image)
      for (size_t c = 0; c < 3; ++c) p[c] = image->channel(channels_[s][c]).data->data();
    return p;
  }

  relight::Inputs inputPlanes(const InputOf& input) const {
    relight::Inputs ri;
    ri.width = width_;
    ri.height = height_;
    ri.x0 = data_.x0;
    ri.y0 = data_.y0;
    ri.N = rgbPlanes(input(kN), kN);
    ri.P = rgbPlanes(input(kP), kP);
    ri.albedo = rgbPlanes(input(kAlbedo), kAlbedo);
    if (const Image* im = input(kId)) ri.id = im->channel(channels_[kId][0]).data->data();
    if (const Image* im = input(kCoverage)) ri.coverage = im->channel(channels_[kCoverage][0]).data->data();
    if (const Image* im = input(kDepth); im && im->find(channels_[kDepth][0]))
      ri.depth = im->channel(channels_[kDepth][0]).data->data();
    return ri;
  }

  relight::Outputs outputPlanes(OutputPlanes& planes) const {
    relight::Outputs ro;
    ro.ambient = planes.rgb("ambient");
    ro.diffuse = planes.rgb("diffuse");
    ro.specular = planes.rgb("specular");
    ro.lighting = planes.rgb("lighting");
    for (const Light* l : relight::directLights(lights_)) {
      ro.lightDiffuse.push_back(planes.rgb("diffuse_" + l->name));
      ro.lightSpecular.push_back(planes.rgb("specular_" + l->name));
    }
    return ro;
  }

  static void report(graph::ComputeContext& ctx, const relight::Counts& counts, const relight::Setup& setup) {
    ctx.counters["unlit_pixels"] = double(counts.unlit());
    ctx.counters["background_pixels"] = double(counts.background);
    ctx.counters["non_finite_pixels"] = double(counts.nonFinite);
    ctx.counters["unknown_material_pixels"] = double(counts.unknownId);
    ctx.counters["screen_space_shadowed"] = double(counts.shadowed);
    ctx.counters["edge_position_from_depth"] = double(counts.positionFromDepth);
    ctx.counters["edge_position_from_neighbour"] = double(counts.positionFromNeighbour);
    ctx.counters["edge_without_position"] = double(counts.noPosition);
    ctx.counters["short_normals"] = double(counts.shortNormals);
    ctx.counters["edge_pixels_split"] = double(counts.edgesSplit);
    ctx.counters["bounded_light_samples"] = double(counts.bounded);
    ctx.counters["footprint_light_samples"] = double(counts.footprint);
    ctx.counters["shadow_grid_light_samples"] = double(counts.shadowGrids);
    ctx.counters["area_samples_from_corners"] = double(counts.areaShared);
    ctx.counters["shadows_from_marched_centres"] = double(counts.shadowsShared);
    if (counts.bounded)
      ctx.warn(std::to_string(counts.bounded) + " light samples were clamped: the new light would add more than the "
               "pixel's materials reflect of it at any normal within the spread of its pixel-filtered normal (|N| < "
               "1: the pixel's samples saw different normals, as on a crease), a highlight the widened lobe lines up "
               "where no normal of the pixel does (docs/relight.md, \"A stability bound\")");
    if (counts.nonFinite)
      ctx.warn(std::to_string(counts.nonFinite) + " pixels have NaN or Inf in N, P, albedo, id or the beauty (or a zero "
               "normal on a surface); they are left unlit (0, the beauty 0)");
    if (counts.unknownId)
      ctx.warn(std::to_string(counts.unknownId) + " pixels have a material id beyond the " +
               std::to_string(setup.materials.size()) + " materials (or, by Cryptomatte, a material 'materials' "
               "does not name); they are left unlit");
    if (counts.noPosition)
      ctx.warn(std::to_string(counts.noPosition) + " pixels have a normal but no position (P = 0), no finite "
               "depth and no neighbour with one; they are left unlit");
  }

  std::optional<Camera> cameraFrom(const nlohmann::json& param, int w, int h) const {
    if (param.empty()) return std::nullopt;
    return parseCamera(JsonReader(param, where_, "parameter 'camera'"), std::pair{w, h});
  }

  std::string where_;
  std::vector<relight::RelightLight> lights_, oldLights_;
  std::vector<std::string> replaces_;
  bool fit_ = false, clusters_ = false;
  // The most material ids "fit" takes (each costs a material in the fit and its file).
  static constexpr int kMostFittedIds = 4096;
  std::string fitFile_;
  uint64_t residualParams_ = 0;
  uint64_t unlitParams_ = 0;  // every parameter but 'lights' (the last bounce's key)
  relight::MaterialInfo uniform_;
  std::vector<relight::MaterialInfo> byId_;
  std::map<std::string, relight::MaterialInfo> byName_;
  nlohmann::json cameraParam_;
  std::vector<cryptomatte::Rank> ranks_;
  std::vector<int> slot_;
  std::vector<std::vector<std::string>> channels_;
  std::vector<std::string> channels_out_;
  int width_ = 0, height_ = 0;  // the data window's
  Box data_, display_;
  bool hasAmbient_ = false;
  bool shadowPlanes_ = true, shadowCurvature_ = true;
  bool bounce_ = false, ground_ = false, bounceSpecular_ = false;
  float cut_ = 0.0f;
  int factor_ = 1;
  int shadowFactor_ = 1;
  float pixelFilter_ = 0.0f;
};

}  // namespace

graph::OpSpec relightOp() {
  return {"relight", "new lights on N, P and albedo passes with the renderer's lights and models (docs/relight.md)",
          {{"N", graph::InputArity::One, "world-space unit normal, 3 channels (passes.N; 0 on background)"},
           {"P", graph::InputArity::One, "world-space position, 3 channels (passes.P; 0 on background)"},
           {"albedo", graph::InputArity::One, "surface colour Cs after textures (passes.albedo)"},
           {"id", graph::InputArity::Optional, "material id, 1 channel (passes.material): shade per material"},
           {"depth", graph::InputArity::Optional, "depth along the camera axis for screen-space shadows (else from P)"},
           {"coverage", graph::InputArity::Optional,
            "scales the new lighting: one channel, or a layer's A (passes.beauty), for antialiased edges"},
           {"cryptomatte", graph::InputArity::Optional,
            "materials by coverage: a Cryptomatte layer group (passes.ViewLayer.CryptoMaterial); each pixel shaded "
            "per material of 'materials' (by name) and weighted by its coverage"},
           {"beauty", graph::InputArity::Optional, "delta mode: output beauty = beauty - old passes + new lighting"},
           {"old_ambient", graph::InputArity::Optional, "delta mode: an old ambient pass to subtract"},
           {"old_diffuse", graph::InputArity::Optional, "delta mode: the old light's diffuse pass (diffuse_<light>)"},
           {"old_specular", graph::InputArity::Optional, "delta mode: the old light's specular pass (specular_<light>)"},
           {"old_group", graph::InputArity::Optional,
            "delta mode: a light group to remove, all of that light's light (Cycles' Combined_<light>)"},
           {"old_direct", graph::InputArity::Optional,
            "with 'old_lights': the render's direct light from them, diffuse and specular (Cycles: DiffDir x DiffCol "
            "+ GlossDir x GlossCol; prism: diffuse + specular), which the 'residual' layer compares with their relight"},
           {"old_diffuse_direct", graph::InputArity::Optional,
            "with 'old_lights': the render's direct diffuse light from them (Cycles: DiffDir x DiffCol; prism: "
            "diffuse), with 'old_specular_direct': what \"fit\" fits to and 'replaces' divides (and the residual "
            "compares, without 'old_direct')"},
           {"old_specular_direct", graph::InputArity::Optional,
            "with 'old_lights': the render's direct glossy light from them (Cycles: GlossDir x GlossCol; prism: "
            "specular)"}},
          {{"lights", graph::ParamType::Json, nullptr,
            "lights as an array [{\"name\": ..., light}] or by name {\"name\": light}, each a scene's (point, "
            "distant, spot, ambient), {\"blender\": {...}} or Blender's own keys; per light also enabled (true; false: "
            "it lights nothing, its passes kept), solo (false; true on any light: the soloed lights alone), "
            "screen_space_shadows (false), steps (32), thickness (0.5, scene units), max_distance (0: to the light), shadow_samples (1, "
            "or 4, 9, 16: marches over each pixel's footprint, for partly shadowed edge pixels)"},
           {"old_lights", graph::ParamType::Json, nlohmann::json::array(),
            "the lights the render was made with, as 'lights' takes them: relit as the new ones are and compared "
            "with the 'old_direct' input, a 'residual' layer (relit - rendered) that shows where the relight cannot "
            "be trusted (docs/relight.md, \"The residual\"); []: none"},
           {"material", graph::ParamType::Json, nlohmann::json::object(),
            "one material for every pixel: {\"model\": ..., parameters}; {}: per material id"},
           {"materials", graph::ParamType::Json, nlohmann::json::object(),
            "per id: an array of materials in id order, or {\"name\": material} overriding the header's "
            "prism:materials by name, or naming the Cryptomatte manifest's materials; or \"fit\": a Principled "
            "material per id, Cryptomatte name or (with neither) cluster of the albedo, written as a material.id "
            "layer, fitted so that 'old_lights' relit through it reproduce "
            "'old_diffuse_direct' and 'old_specular_direct' (docs/relight.md, \"Materials fitted from the render\")"},
           {"fit_file", graph::ParamType::OutputFile, "",
            "with \"fit\": a JSON file the fit is written to by a run (resolved against the output folder as a "
            "write's file; prism view and evaluate write none), its 'materials' ready to paste as that parameter, "
            "with each material's residual; \"\": none"},
           {"replaces", graph::ParamType::Json, nlohmann::json::array(),
            "names of 'old_lights' the new lights replace, taken out of the beauty by their relight where the render "
            "has no light group of them, bounded by the render's own direct light (docs/relight.md, \"Renders "
            "without light groups\"); []: none"},
           {"camera", graph::ParamType::Json, nlohmann::json::object(),
            "{from, to, up, fov}, or {\"blender\": {...}} in Blender's terms (docs/relight.md), when the header has no camera; {}: the header's"},
           {"bounce", graph::ParamType::Boolean, false,
            "add one diffuse bounce of the new lights, gathered from the visible surfaces (screen space; an "
            "'indirect' layer; docs/relight.md)"},
           {"shadow_planes", graph::ParamType::Boolean, true,
            "with screen-space shadows: the frame's large planes (each holding a tenth of the visible surface, a "
            "floor or a back wall) hide a light on their far side also where the screen does not show them, behind "
            "what hides them and beyond the frame's edge (docs/relight.md, \"Planes as occluders\"); false: only "
            "what the camera sees occludes"},
           {"shadow_curvature", graph::ParamType::Boolean, true,
            "with screen-space shadows: a convex curved surface (a sphere, a cylinder's side) is as deep behind "
            "each visible point as its chord there, 2R(N.V) from its curvature, where that is more than the light's "
            "'thickness' (docs/relight.md, \"Curved surfaces' depth\"); false: every surface 'thickness' deep"},
           {"ground", graph::ParamType::Boolean, false,
            "with 'bounce': the plane most visible pixels lie on (a floor) continues beyond the frame and behind "
            "objects as more emitters, lit by the new lights unshadowed (docs/relight.md)"},
           {"bounce_specular", graph::ParamType::Boolean, false,
            "with 'bounce': each material's specular lobe reflects the bounce's emitters too (glossy indirect "
            "light, a metal's only indirect light; docs/relight.md)"},
           {"bounce_cut", graph::ParamType::Number, 0.0,
            "with 'bounce': a cluster of emitters whose bounding sphere subtends less than this (radians) from a "
            "pixel is taken as one emitter (docs/relight.md, \"The emitters' tree\"); 0: every emitter for every pixel",
            {}, 0.0, 1.0},
           {"pixel_filter", graph::ParamType::Number, 0.0,
            "the render's pixel filter, Blackman-Harris of this width in pixels (Cycles' default 1.5): a highlight "
            "narrower than its footprint is averaged over it, as the render did; 0: each pixel's centre, as prism's "
            "own 1-spp renders (docs/relight.md)",
            {}, 0.0, 8.0},
           {"shadow_resolution", graph::ParamType::Integer, 1,
            "with screen-space shadows: march from the centre of one pixel of every n x n (1, 2 or 4); a pixel "
            "between takes their shadow where they are all on its surface and agree, and marches where not; 0: from "
            "the frame's size, no fewer centres than 640 x 360 (docs/relight.md)",
            {}, 0, 4},
           {"bounce_resolution", graph::ParamType::Integer, 1,
            "with 'bounce': gather at one pixel of every n x n (1, 2 or 4) and share it with the pixels round it "
            "on the same surface, edge-aware; 0: from the frame's size, at least 16384 gathers (docs/relight.md)",
            {}, 0, 4}},
          [] { return std::make_unique<Relight>(); }};
}

}  // namespace prism::nodes
