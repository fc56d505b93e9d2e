#include "logpolar/logpolar.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <numbers>
#include <span>
#include <sstream>
#include <stdexcept>
#include <string>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

namespace fovea::logpolar {
namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;
// The MONO8 window kernel (detail::Bundle): a 64-byte window of a row, 8 lanes of 8 px.
constexpr int kWindowPx = 64;
constexpr int kLanes = 8;
constexpr int kLanePx = 8;
// How many window rows ahead the window kernel prefetches.
constexpr int kPrefetchRows = 128;

template <typename T>
std::string range_error(const char* name, T value, const char* range) {
  std::ostringstream s;
  s << "logpolar::Retina: parameter '" << name << "' = " << value << " is out of range " << range;
  return s.str();
}

#if defined(__x86_64__)
// Byte masks: kFirstBytes[n] keeps the first n of 16 bytes.
struct ByteMasks {
  alignas(16) std::uint8_t m[17][16];
  constexpr ByteMasks() : m{} {
    for (int n = 0; n <= 16; ++n) {
      for (int i = 0; i < 16; ++i) m[n][i] = i < n ? 0xFF : 0x00;
    }
  }
};
constexpr ByteMasks kFirstBytes;

// pshufb controls gathering the B and G (one register) or R bytes of the first n of 5 BGR pixels
// into the low and high 8 bytes, so one psadbw sums a channel per half. 0x80 clears a byte.
struct BgrShuffles {
  alignas(16) std::uint8_t bg[6][16];
  alignas(16) std::uint8_t r[6][16];
  constexpr BgrShuffles() : bg{}, r{} {
    for (int n = 0; n <= 5; ++n) {
      for (int i = 0; i < 16; ++i) {
        bg[n][i] = 0x80;
        r[n][i] = 0x80;
      }
      for (int k = 0; k < n; ++k) {
        bg[n][k] = static_cast<std::uint8_t>(3 * k);
        bg[n][8 + k] = static_cast<std::uint8_t>(3 * k + 1);
        r[n][k] = static_cast<std::uint8_t>(3 * k + 2);
      }
    }
  }
};
constexpr BgrShuffles kBgrShuffles;

// Sum of `len` bytes at p with 16-byte SAD steps (SSE2, in every x86-64). Runs of up to 16 px
// take no loop iteration, so run ends cost no mispredicted branch. Reads up to 15 bytes past the
// run: the caller guarantees they are inside the image buffer.
inline std::uint32_t sum_bytes_sse2(const std::uint8_t* p, int len) noexcept {
  const __m128i zero = _mm_setzero_si128();
  __m128i acc = zero;
  for (; len > 16; len -= 16, p += 16) {
    acc = _mm_add_epi64(acc,
                        _mm_sad_epu8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p)), zero));
  }
  const __m128i last =
      _mm_and_si128(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p)),
                    _mm_load_si128(reinterpret_cast<const __m128i*>(kFirstBytes.m[len])));
  acc = _mm_add_epi64(acc, _mm_sad_epu8(last, zero));
  return static_cast<std::uint32_t>(_mm_cvtsi128_si32(acc) +
                                    _mm_cvtsi128_si32(_mm_unpackhi_epi64(acc, acc)));
}

// Sums of B, G, R over `len` BGR pixels at p, 5 pixels (15 bytes) per step, two steps unrolled
// so that runs of up to 10 px take no loop iteration. Reads up to 32 bytes past the run start of
// the last step: the caller guarantees they are inside the image buffer.
__attribute__((target("ssse3"))) inline void sum_bgr_ssse3(const std::uint8_t* p, int len,
                                                           std::uint32_t out[3]) noexcept {
  const __m128i zero = _mm_setzero_si128();
  __m128i bg = zero;
  __m128i r = zero;
  const auto step = [&](const std::uint8_t* q, int n) __attribute__((target("ssse3"))) {
    const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(q));
    const __m128i cbg = _mm_load_si128(reinterpret_cast<const __m128i*>(kBgrShuffles.bg[n]));
    const __m128i cr = _mm_load_si128(reinterpret_cast<const __m128i*>(kBgrShuffles.r[n]));
    bg = _mm_add_epi64(bg, _mm_sad_epu8(_mm_shuffle_epi8(v, cbg), zero));
    r = _mm_add_epi64(r, _mm_sad_epu8(_mm_shuffle_epi8(v, cr), zero));
  };
  for (; len > 10; len -= 10, p += 30) {
    step(p, 5);
    step(p + 15, 5);
  }
  const int first = std::min(len, 5);
  step(p, first);
  step(p + 15, len - first);
  out[0] = static_cast<std::uint32_t>(_mm_cvtsi128_si32(bg));
  out[1] = static_cast<std::uint32_t>(_mm_cvtsi128_si32(_mm_unpackhi_epi64(bg, bg)));
  out[2] = static_cast<std::uint32_t>(_mm_cvtsi128_si32(r));
}

// Slot k of a bundle as a copy of slot 0: unused slots write cell 0 again, with its value.
detail::Bundle with_slot_repeated(detail::Bundle bundle, int k) {
  bundle.cell[k] = bundle.cell[0];
  bundle.inv_count[k] = bundle.inv_count[0];
  bundle.lane_last[k] = bundle.lane_last[0];
  bundle.lane_before[k] = bundle.lane_before[0];
  return bundle;
}

// The MONO8 window kernel over the tables of detail::Bundle. Writes every cell of every bundle;
// `lane_sums` holds 8 per bundle.
__attribute__((target("avx512f,avx512bw,avx512vl,avx512vbmi"))) void map_windows(
    const std::uint8_t* image, int bpp, const detail::WindowTables& tables,
    std::uint64_t* lane_sums, float* out) noexcept {
  const std::span<const detail::WindowGroup> groups = tables.groups;
  const detail::WindowRow* rows = tables.rows.data();
  const std::uint32_t* offsets = tables.offsets.data();
  const std::span<const detail::Bundle> bundles = tables.bundles;
  // Lane l's byte i reads window byte start[l] + bpp i: start[l] spread over its lane, plus bpp i.
  alignas(64) std::uint8_t spread[64];
  alignas(64) std::uint8_t offset[64];
  for (int j = 0; j < 64; ++j) {
    spread[j] = static_cast<std::uint8_t>(j / kLanePx);
    offset[j] = static_cast<std::uint8_t>(bpp * (j % kLanePx));
  }
  const __m512i spread_v = _mm512_load_si512(spread);
  const __m512i offset_v = _mm512_load_si512(offset);
  const __m512i zero = _mm512_setzero_si512();
  std::uint64_t* slot = lane_sums;
  for (const detail::WindowGroup& group : groups) {
    for (std::int32_t b = 0; b < group.bundles; ++b, slot += kLanes) {
      __m512i acc = zero;
      for (std::int32_t r = 0; r < group.rows; ++r, ++rows, ++offsets) {
        // The windows come in bundle order, not in image order, which defeats the hardware
        // prefetchers when the image is not in cache (a fresh camera frame): fetch ahead from
        // the table, which knows the addresses (offsets is padded by kPrefetchRows).
        _mm_prefetch(reinterpret_cast<const char*>(image + offsets[kPrefetchRows]), _MM_HINT_T0);
        _mm_prefetch(reinterpret_cast<const char*>(image + offsets[kPrefetchRows] + 63),
                     _MM_HINT_T0);
        std::uint64_t starts;
        std::memcpy(&starts, rows->start, sizeof starts);
        const __m512i index = _mm512_add_epi8(
            _mm512_shuffle_epi8(_mm512_set1_epi64(static_cast<long long>(starts)), spread_v),
            offset_v);
        const __m512i lanes =
            _mm512_maskz_permutexvar_epi8(rows->mask, index, _mm512_loadu_si512(image + *offsets));
        acc = _mm512_add_epi64(acc, _mm512_sad_epu8(lanes, zero));
      }
      _mm512_storeu_si512(slot, acc);
    }
  }
  // Cell sums from the lane sums. One lane per cell: a permute picks cell k's lane. Otherwise,
  // with P the prefix sums of the lanes, a cell owning lanes f ... l has P[l] - P[f - 1] (lane
  // index 8 picks 0). Zen 4 has two shuffle pipes: this write-out is counted in shuffles.
  const __m256i zero8 = _mm256_setzero_si256();
  for (std::size_t b = 0; b < bundles.size(); ++b) {
    const detail::Bundle& bundle = bundles[b];
    // (maskz: GCC 12's plain _mm512_cvtepi64_epi32 trips -Wmaybe-uninitialized.)
    const __m256i lanes = _mm512_maskz_cvtepi64_epi32(0xFF, _mm512_loadu_si512(lane_sums + 8 * b));
    const __m256i last =
        _mm256_cvtepu8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(bundle.lane_last)));
    __m256i sum;
    if (bundle.one_lane_each) {
      sum = _mm256_permutexvar_epi32(last, lanes);
    } else {
      __m256i prefix = _mm256_add_epi32(lanes, _mm256_alignr_epi32(lanes, zero8, 7));
      prefix = _mm256_add_epi32(prefix, _mm256_alignr_epi32(prefix, zero8, 6));
      prefix = _mm256_add_epi32(prefix, _mm256_alignr_epi32(prefix, zero8, 4));
      const __m256i before = _mm256_cvtepu8_epi32(
          _mm_loadl_epi64(reinterpret_cast<const __m128i*>(bundle.lane_before)));
      sum = _mm256_sub_epi32(_mm256_permutex2var_epi32(prefix, last, zero8),
                             _mm256_permutex2var_epi32(prefix, before, zero8));
    }
    // Eight plain stores through memory rather than lane extracts (shuffles) or a vscatterdps
    // (which GCC makes of a loop over the lanes, slower still on Zen 4).
    alignas(32) float mean[8];
    _mm256_store_ps(mean,
                    _mm256_mul_ps(_mm256_cvtepu32_ps(sum), _mm256_loadu_ps(bundle.inv_count)));
    const auto put = [&](int k) {
      std::uint32_t bits;
      std::memcpy(&bits, mean + k, sizeof bits);
      std::memcpy(out + bundle.cell[k], &bits, sizeof bits);
    };
    put(0);
    put(1);
    put(2);
    put(3);
    put(4);
    put(5);
    put(6);
    put(7);
  }
}
#endif

}  // namespace

Retina::Retina(int width_px, int height_px, const Geometry& geometry, double centre_x_px,
               double centre_y_px, bool use_simd)
    : width_px_(width_px),
      height_px_(height_px),
      sectors_(geometry.sectors),
      log_rings_(geometry.rings) {
  if (width_px < 1 || width_px > 16384) {
    throw std::invalid_argument(range_error("width_px", width_px, "[1, 16384]"));
  }
  if (height_px < 1 || height_px > 16384) {
    throw std::invalid_argument(range_error("height_px", height_px, "[1, 16384]"));
  }
  if (sectors_ < 4 || sectors_ > 4096) {
    throw std::invalid_argument(range_error("sectors", sectors_, "[4, 4096]"));
  }
  if (log_rings_ < 1 || log_rings_ > 1024) {
    throw std::invalid_argument(range_error("rings", log_rings_, "[1, 1024]"));
  }
  // Defaults of anchors.md (Bernardino's CLogPolarCam): the ideal rho_min makes a sector 1 px wide
  // at the fovea border; the ideal factor makes cells square.
  rho_min_px_ = geometry.rho_min_px == 0.0 ? 1.0 / (2.0 * std::tan(std::numbers::pi / sectors_))
                                           : geometry.rho_min_px;
  log_factor_ = geometry.log_factor == 0.0 ? 1.0 + kTwoPi / sectors_ : geometry.log_factor;
  if (!(rho_min_px_ >= 0.5 && rho_min_px_ <= 4096.0)) {
    throw std::invalid_argument(
        range_error("rho_min_px", rho_min_px_, "[0.5, 4096] (0 = default)"));
  }
  if (!(log_factor_ > 1.0 && log_factor_ <= 4.0)) {
    throw std::invalid_argument(range_error("log_factor", log_factor_, "(1, 4] (0 = default)"));
  }
  centre_x_px_ = centre_x_px < 0.0 ? (width_px - 1) / 2.0 : centre_x_px;
  centre_y_px_ = centre_y_px < 0.0 ? (height_px - 1) / 2.0 : centre_y_px;
  if (!(centre_x_px_ <= width_px - 1.0)) {
    throw std::invalid_argument(
        range_error("centre_x_px", centre_x_px_, "[0, width_px - 1] (negative = image centre)"));
  }
  if (!(centre_y_px_ <= height_px - 1.0)) {
    throw std::invalid_argument(
        range_error("centre_y_px", centre_y_px_, "[0, height_px - 1] (negative = image centre)"));
  }
  // Linear foveal rings about 1 px wide (iCub: the first lambda / (lambda - 1) rings are linear),
  // so the fovea keeps full resolution radially and meets the first logarithmic ring, whose width
  // rho_min (k - 1) is also about 1 px with the defaults.
  fovea_rings_ = std::max(1, static_cast<int>(std::lround(rho_min_px_)));
  fovea_ring_width_px_ = rho_min_px_ / fovea_rings_;
  inv_log_k_ = 1.0 / std::log(log_factor_);
#if defined(__x86_64__)
  has_ssse3_ = use_simd && __builtin_cpu_supports("ssse3");
  // The window kernel reads whole 64-byte windows inside a row.
  window_kernel_ = use_simd && width_px_ >= kWindowPx && __builtin_cpu_supports("avx512f") &&
                   __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512vl") &&
                   __builtin_cpu_supports("avx512vbmi");
#else
  (void)use_simd;
#endif

  const int n_cells = cells();
  const std::size_t n_pixels = static_cast<std::size_t>(width_px_) * height_px_;
  cell_of_pixel_.resize(n_pixels);
  pixel_count_.assign(n_cells, 0);
  std::vector<double> sum_x(n_cells, 0.0);
  std::vector<double> sum_y(n_cells, 0.0);
  row_first_run_.resize(height_px_ + 1);
  runs_.clear();
  for (int y = 0; y < height_px_; ++y) {
    row_first_run_[y] = static_cast<std::int32_t>(runs_.size());
    for (int x = 0; x < width_px_; ++x) {
      const int cell = cell_at(x, y);
      cell_of_pixel_[static_cast<std::size_t>(y) * width_px_ + x] = cell;
      ++pixel_count_[cell];
      sum_x[cell] += x;
      sum_y[cell] += y;
      if (!runs_.empty() && runs_.back().cell == cell && x > 0) {
        runs_.back().end_x = x + 1;
      } else {
        runs_.push_back({x + 1, cell});
      }
    }
  }
  row_first_run_[height_px_] = static_cast<std::int32_t>(runs_.size());

  inv_count_.resize(n_cells);
  cell_centre_px_.resize(n_cells);
  empty_cells_.clear();
  empty_source_.clear();
  for (int cell = 0; cell < n_cells; ++cell) {
    const int ring = cell / sectors_;
    const int sector = cell % sectors_;
    if (pixel_count_[cell] > 0) {
      inv_count_[cell] = 1.0f / static_cast<float>(pixel_count_[cell]);
      cell_centre_px_[cell] = {sum_x[cell] / pixel_count_[cell], sum_y[cell] / pixel_count_[cell]};
      continue;
    }
    inv_count_[cell] = 0.0f;
    const double theta = (sector + 0.5) * kTwoPi / sectors_;
    const double rho = ring_centre_rho_px(ring);
    const double x = centre_x_px_ + rho * std::cos(theta);
    const double y = centre_y_px_ + rho * std::sin(theta);
    cell_centre_px_[cell] = {x, y};
    const int xi = std::clamp(static_cast<int>(std::lround(x)), 0, width_px_ - 1);
    const int yi = std::clamp(static_cast<int>(std::lround(y)), 0, height_px_ - 1);
    empty_cells_.push_back(cell);
    empty_source_.push_back({xi, yi});
  }
  if (window_kernel_) {
    build_window_kernel(1, mono_windows_);
    build_window_kernel(3, bgr_windows_);
    lanes_ = std::make_shared<LaneSums>();
    for (auto& slot : lanes_->slots) {
      slot.sums.resize(kLanes *
                       std::max(mono_windows_.bundles.size(), bgr_windows_.bundles.size()));
    }
  }
}

void Retina::build_window_kernel(int bpp, detail::WindowTables& tables) const {
  const int n_cells = cells();
  // bpp bytes per pixel: a window holds 64 / bpp px; a cell has one slot (output value) per
  // channel, each with its own lanes; a lane holds one channel of up to 8 px.
  const int window_px = kWindowPx / bpp;
  // The runs of each cell in row order. A cell without pixels gets its source pixel as a run of
  // 1 px (mean = that pixel, 1 / count = 1), so the kernel writes every cell and map() needs no
  // empty-cell pass.
  struct CellRun {
    int y, x, len;
  };
  std::vector<int> first(n_cells + 1, 0);
  for (const Run& r : runs_) ++first[r.cell + 1];
  for (const int c : empty_cells_) ++first[c + 1];
  for (int c = 0; c < n_cells; ++c) first[c + 1] += first[c];
  std::vector<CellRun> cell_runs(static_cast<std::size_t>(first[n_cells]));
  {
    std::vector<int> next(first.begin(), first.end() - 1);
    for (int y = 0; y < height_px_; ++y) {
      int x = 0;
      for (int r = row_first_run_[y]; r < row_first_run_[y + 1]; ++r) {
        cell_runs[next[runs_[r].cell]++] = {y, x, runs_[r].end_x - x};
        x = runs_[r].end_x;
      }
    }
    for (std::size_t i = 0; i < empty_cells_.size(); ++i) {
      cell_runs[next[empty_cells_[i]]++] = {empty_source_[i].y, empty_source_[i].x, 1};
    }
  }
  const auto inv_count = [&](int c) { return pixel_count_[c] > 0 ? inv_count_[c] : 1.0f; };
  // Lanes a cell needs: its pieces of at most 8 px in its busiest row. A cell whose runs in one
  // row span more than a window, or that needs more than 8 lanes, is wide: it gets a bundle of
  // its own, with as many window rows per image row as its runs need.
  constexpr int kWide = kLanes + 1;
  std::vector<int> lanes(n_cells, 0);
  std::vector<int> cell_rows(n_cells, 0);
  for (int c = 0; c < n_cells; ++c) {
    for (int i = first[c]; i < first[c + 1];) {
      const int y = cell_runs[i].y;
      ++cell_rows[c];
      const int x0 = cell_runs[i].x;
      int pieces = 0;
      int x1 = x0;
      for (; i < first[c + 1] && cell_runs[i].y == y; ++i) {
        pieces += (cell_runs[i].len + kLanePx - 1) / kLanePx;
        x1 = cell_runs[i].x + cell_runs[i].len;
      }
      lanes[c] =
          std::max(lanes[c], x1 - x0 > window_px || bpp * pieces > kLanes ? kWide : bpp * pieces);
    }
  }

  // The open bundle's extent per row, to check that a cell still fits in one window a row.
  std::vector<int> row_lo(height_px_, std::numeric_limits<int>::max());
  std::vector<int> row_hi(height_px_, std::numeric_limits<int>::min());
  const auto fits = [&](int c) {
    for (int i = first[c]; i < first[c + 1]; ++i) {
      const CellRun& r = cell_runs[i];
      if (std::max(row_hi[r.y], r.x + r.len) - std::min(row_lo[r.y], r.x) > window_px) {
        return false;
      }
    }
    return true;
  };
  const auto uncovered_rows = [&](int c) {
    int count = 0;
    for (int i = first[c]; i < first[c + 1]; ++i) {
      const int y = cell_runs[i].y;
      if ((i == first[c] || cell_runs[i - 1].y != y) &&
          row_hi[y] == std::numeric_limits<int>::min()) {
        ++count;
      }
    }
    return count;
  };
  // Seed order: above and below the centre, cells side by side in a row are the sectors of one
  // ring; left and right of it, the rings of one sector.
  std::vector<int> seeds;
  const auto row_wise = [&](int sector) {
    const double theta = (sector + 0.5) * kTwoPi / sectors_;
    return std::abs(std::sin(theta)) >= std::abs(std::cos(theta));
  };
  for (int ring = 0; ring < rings_total(); ++ring) {
    for (int sector = 0; sector < sectors_; ++sector) {
      if (row_wise(sector)) seeds.push_back(ring * sectors_ + sector);
    }
  }
  for (int sector = 0; sector < sectors_; ++sector) {
    if (row_wise(sector)) continue;
    for (int ring = 0; ring < rings_total(); ++ring) seeds.push_back(ring * sectors_ + sector);
  }

  struct Piece {
    int lane, x, len, channel;
  };
  std::vector<std::vector<Piece>> row_pieces(height_px_);
  std::vector<detail::Bundle> bundles;
  std::vector<std::vector<detail::WindowRow>> bundle_rows;
  std::vector<std::vector<std::uint32_t>> bundle_offsets;
  const auto add_window = [&](int y, const Piece* pieces, std::size_t n) {
    // The window starts at the first piece's first byte, moved left if it would leave the row.
    int b0 = bpp * width_px_;
    for (std::size_t k = 0; k < n; ++k) b0 = std::min(b0, bpp * pieces[k].x);
    b0 = std::min(b0, bpp * width_px_ - kWindowPx);
    detail::WindowRow window{};
    for (std::size_t k = 0; k < n; ++k) {
      const Piece& p = pieces[k];
      window.start[p.lane] = static_cast<std::uint8_t>(bpp * p.x + p.channel - b0);
      window.mask |= ((std::uint64_t{1} << p.len) - 1) << (kLanePx * p.lane);
    }
    bundle_rows.back().push_back(window);
    bundle_offsets.back().push_back(static_cast<std::uint32_t>(y * bpp * width_px_ + b0));
  };
  std::vector<int> lane_first(n_cells, 0);
  std::vector<char> assigned(n_cells, 0);
  for (const int c : seeds) {
    if (assigned[c]) continue;
    assigned[c] = 1;
    detail::Bundle bundle{};
    bundles.emplace_back();
    bundle_rows.emplace_back();
    bundle_offsets.emplace_back();
    if (lanes[c] == kWide) {
      // One cell alone: each channel on 8 / bpp lanes, each run in windows of 8 / bpp pieces.
      const int per_channel = kLanes / bpp;
      for (int ch = 0; ch < bpp; ++ch) {
        bundle.cell[ch] = bpp * c + ch;
        bundle.inv_count[ch] = inv_count(c);
        bundle.lane_last[ch] = static_cast<std::uint8_t>((ch + 1) * per_channel - 1);
        bundle.lane_before[ch] = static_cast<std::uint8_t>(ch > 0 ? ch * per_channel - 1 : 8);
      }
      for (int k = bpp; k < kLanes; ++k) bundle = with_slot_repeated(bundle, k);
      const int chunk_px = per_channel * kLanePx;
      for (int i = first[c]; i < first[c + 1]; ++i) {
        const CellRun& r = cell_runs[i];
        for (int x = r.x; x < r.x + r.len; x += chunk_px) {
          Piece pieces[kLanes];
          std::size_t n = 0;
          for (int ch = 0; ch < bpp; ++ch) {
            int lane = ch * per_channel;
            for (int px = x; px < std::min(x + chunk_px, r.x + r.len); px += kLanePx) {
              pieces[n++] = {lane++, px, std::min(kLanePx, r.x + r.len - px), ch};
            }
          }
          add_window(r.y, pieces, n);
        }
      }
    } else {
      // Grow by the nearby cell (up to 2 rings and 2 sectors from a member) that adds the fewest
      // rows the bundle does not cover yet, then shares the most, while the added rows are at
      // most half of that cell's. (Neighbours at distance 1 only: 14,348 window rows; 2: 13,420.)
      int n = 0;  // slots
      int used = 0;
      std::vector<int> cells_in;
      int y_lo = height_px_;
      int y_hi = -1;
      const auto add = [&](int d) {
        assigned[d] = 1;
        lane_first[d] = used;
        for (int i = first[d]; i < first[d + 1]; ++i) {
          const CellRun& r = cell_runs[i];
          row_lo[r.y] = std::min(row_lo[r.y], r.x);
          row_hi[r.y] = std::max(row_hi[r.y], r.x + r.len);
          y_lo = std::min(y_lo, r.y);
          y_hi = std::max(y_hi, r.y);
        }
        cells_in.push_back(d);
        const int per_channel = lanes[d] / bpp;
        for (int ch = 0; ch < bpp; ++ch, ++n) {
          const int lo = used + ch * per_channel;
          bundle.cell[n] = bpp * d + ch;
          bundle.inv_count[n] = inv_count(d);
          bundle.lane_last[n] = static_cast<std::uint8_t>(lo + per_channel - 1);
          bundle.lane_before[n] = static_cast<std::uint8_t>(lo > 0 ? lo - 1 : 8);
        }
        used += lanes[d];
      };
      add(c);
      while (n + bpp <= kLanes) {
        int best = -1;
        int best_new = std::numeric_limits<int>::max();
        int best_shared = 0;
        for (const int member : cells_in) {
          const int ring = member / sectors_;
          const int sector = member % sectors_;
          for (int dr = -2; dr <= 2; ++dr) {
            if (ring + dr < 0 || ring + dr >= rings_total()) continue;
            for (int ds = -2; ds <= 2; ++ds) {
              const int d = (ring + dr) * sectors_ + (sector + ds + sectors_) % sectors_;
              if (assigned[d] || lanes[d] == kWide || used + lanes[d] > kLanes || !fits(d)) {
                continue;
              }
              const int fresh = uncovered_rows(d);
              const int shared = cell_rows[d] - fresh;
              if (fresh < best_new || (fresh == best_new && shared > best_shared)) {
                best = d;
                best_new = fresh;
                best_shared = shared;
              }
            }
          }
        }
        if (best < 0 || 2 * best_new > cell_rows[best]) break;
        add(best);
      }
      // Unused slots repeat the first cell: the kernel writes all 8, the same value twice.
      for (int k = n; k < kLanes; ++k) bundle = with_slot_repeated(bundle, k);
      // Split the runs into pieces of at most 8 px, a cell's pieces of a row in its lanes (per
      // channel, in that channel's lanes).
      for (const int cell : cells_in) {
        const int per_channel = lanes[cell] / bpp;
        int piece = 0;
        for (int i = first[cell]; i < first[cell + 1]; ++i) {
          const CellRun& r = cell_runs[i];
          if (i == first[cell] || cell_runs[i - 1].y != r.y) piece = 0;
          for (int x = r.x; x < r.x + r.len; x += kLanePx, ++piece) {
            for (int ch = 0; ch < bpp; ++ch) {
              row_pieces[r.y].push_back({lane_first[cell] + ch * per_channel + piece, x,
                                         std::min(kLanePx, r.x + r.len - x), ch});
            }
          }
        }
      }
      for (int y = y_lo; y <= y_hi; ++y) {
        row_lo[y] = std::numeric_limits<int>::max();
        row_hi[y] = std::numeric_limits<int>::min();
        if (row_pieces[y].empty()) continue;
        add_window(y, row_pieces[y].data(), row_pieces[y].size());
        row_pieces[y].clear();
      }
    }
    bundles.back() = bundle;
  }

  // Bundles in order of their window-row count, so the kernel runs each bundle's rows in a loop
  // of a trip count that only changes between groups (no mispredicted exits, no per-row store).
  std::vector<std::size_t> order(bundles.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  // Within a group, bundles of one lane per cell first: the write-out's branch on it then changes
  // twice per group, not per bundle.
  for (detail::Bundle& b : bundles) {
    b.one_lane_each = true;
    for (int k = 0; k < kLanes; ++k) {
      b.one_lane_each &= b.lane_before[k] == (b.lane_last[k] > 0 ? b.lane_last[k] - 1 : 8);
    }
  }
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    if (bundle_rows[a].size() != bundle_rows[b].size()) {
      return bundle_rows[a].size() < bundle_rows[b].size();
    }
    return bundles[a].one_lane_each > bundles[b].one_lane_each;
  });
  for (const std::size_t i : order) {
    const auto rows = static_cast<std::int32_t>(bundle_rows[i].size());
    if (tables.groups.empty() || tables.groups.back().rows != rows) {
      tables.groups.push_back({rows, 0});
    }
    ++tables.groups.back().bundles;
    tables.bundles.push_back(bundles[i]);
    tables.rows.insert(tables.rows.end(), bundle_rows[i].begin(), bundle_rows[i].end());
    tables.offsets.insert(tables.offsets.end(), bundle_offsets[i].begin(), bundle_offsets[i].end());
  }
  tables.offsets.insert(tables.offsets.end(), kPrefetchRows, 0u);  // prefetch targets past the end
}

double Retina::rho_max_px() const noexcept {
  return rho_min_px_ * std::pow(log_factor_, log_rings_);
}

double Retina::ring_centre_rho_px(int ring) const noexcept {
  if (ring < fovea_rings_) return (ring + 0.5) * fovea_ring_width_px_;
  return rho_min_px_ * std::pow(log_factor_, ring - fovea_rings_ + 0.5);
}

double Retina::drho_dxi_px(int ring) const noexcept {
  if (ring < fovea_rings_) return fovea_ring_width_px_;
  return ring_centre_rho_px(ring) / inv_log_k_;
}

int Retina::cell_at(double x_px, double y_px) const noexcept {
  const double dx = x_px - centre_x_px_;
  const double dy = y_px - centre_y_px_;
  const double rho = std::hypot(dx, dy);
  double theta = std::atan2(dy, dx);
  if (theta < 0.0) theta += kTwoPi;
  int sector = static_cast<int>(theta * (sectors_ / kTwoPi));
  if (sector >= sectors_) sector = 0;  // theta rounded up to 2 pi
  int ring;
  if (rho < rho_min_px_) {
    ring = std::min(fovea_rings_ - 1, static_cast<int>(rho / fovea_ring_width_px_));
  } else {
    // eq. 2.1: xi = log_k(rho / rho_min); the last ring is open-ended.
    const double xi = std::log(rho / rho_min_px_) * inv_log_k_;
    ring = fovea_rings_ + std::min(log_rings_ - 1, static_cast<int>(xi));
  }
  return ring * sectors_ + sector;
}

bool Retina::map(const cv::Mat& image, cv::Mat& out) const noexcept {
  const int cn = image.channels();
  if (image.cols != width_px_ || image.rows != height_px_ || image.depth() != CV_8U ||
      (cn != 1 && cn != 3)) {
    return false;
  }
  const int type = cn == 1 ? CV_32FC1 : CV_32FC3;
  if (out.rows != rings_total() || out.cols != sectors_ || out.type() != type ||
      !out.isContinuous()) {
    out.create(rings_total(), sectors_, type);
  }
  float* const o = out.ptr<float>();
  const Run* const runs = runs_.data();
  // The window kernels address windows as byte offsets in a continuous image.
  const bool windows = window_kernel_ && image.isContinuous();
  if (!windows) std::fill(o, o + static_cast<std::size_t>(cells()) * cn, 0.0f);
  // Sums are exact in float up to 2^24 / 255 = 65793 pixels per cell and row run; a run is one row.
  if (windows) {
#if defined(__x86_64__)
    // Every cell, empty ones too, is written once by its bundle: no zeroing.
    const detail::WindowTables& tables = cn == 1 ? mono_windows_ : bgr_windows_;
    // The lane sums live with the retina, sized at construction, so that mapping allocates
    // nothing whichever thread maps: two slots, for both eyes mapped at once. A third thread
    // mapping with the same retina at the same time (rare) uses a buffer of its own.
    std::unique_lock<std::mutex> lock;
    std::uint64_t* lane_sums = nullptr;
    for (auto& slot : lanes_->slots) {
      lock = std::unique_lock(slot.mutex, std::try_to_lock);
      if (lock.owns_lock()) {
        lane_sums = slot.sums.data();
        break;
      }
    }
    if (lane_sums == nullptr) {
      thread_local std::vector<std::uint64_t> spare;
      if (spare.size() < lanes_->slots[0].sums.size()) spare.resize(lanes_->slots[0].sums.size());
      lane_sums = spare.data();
    }
    map_windows(image.data, cn, tables, lane_sums, o);
#endif
  } else if (cn == 1) {
    // Integer run sums accumulate in the output's own memory, zeroed above (0.0f is all-zero
    // bits) and converted in place below; may_alias because the same bytes hold floats before
    // and after. Exact up to 2^32 / 255 pixels per cell.
    using AliasingU32 = std::uint32_t __attribute__((may_alias));
    AliasingU32* const acc = reinterpret_cast<AliasingU32*>(o);
    for (int y = 0; y < height_px_; ++y) {
      const std::uint8_t* p = image.ptr<std::uint8_t>(y);
      // The SIMD sums read up to 15 bytes past a run; only the last row has no memory after it.
      const int simd_end = y + 1 < height_px_ ? width_px_ : width_px_ - 16;
      int x = 0;
      for (int r = row_first_run_[y]; r < row_first_run_[y + 1]; ++r) {
        const int end = runs[r].end_x;
        std::uint32_t s = 0;
#if defined(__x86_64__)
        if (end <= simd_end) {
          s = sum_bytes_sse2(p + x, end - x);
          x = end;
        }
#endif
        for (; x < end; ++x) s += p[x];
        acc[runs[r].cell] += s;
      }
    }
    // An integer add per run instead of a convert and a float add: 62 -> 59 us at VGA.
    for (int c = 0; c < cells(); ++c) o[c] = static_cast<float>(acc[c]) * inv_count_[c];
    for (std::size_t i = 0; i < empty_cells_.size(); ++i) {
      const cv::Point src = empty_source_[i];
      o[empty_cells_[i]] = image.ptr<std::uint8_t>(src.y)[src.x];
    }
  } else {
    for (int y = 0; y < height_px_; ++y) {
      const std::uint8_t* p = image.ptr<std::uint8_t>(y);
      // The SIMD sums read up to 32 bytes past a run start; only the last row has no memory
      // after it.
      const int simd_end = y + 1 < height_px_ ? width_px_ : width_px_ - 11;
      int x = 0;
      for (int r = row_first_run_[y]; r < row_first_run_[y + 1]; ++r) {
        const int end = runs[r].end_x;
        std::uint32_t s0 = 0, s1 = 0, s2 = 0;
#if defined(__x86_64__)
        if (has_ssse3_ && end <= simd_end) {
          std::uint32_t sums[3];
          sum_bgr_ssse3(p + 3 * x, end - x, sums);
          s0 = sums[0];
          s1 = sums[1];
          s2 = sums[2];
          x = end;
        }
#endif
        for (; x < end; ++x) {
          s0 += p[3 * x];
          s1 += p[3 * x + 1];
          s2 += p[3 * x + 2];
        }
        float* oc = o + 3 * runs[r].cell;
        oc[0] += static_cast<float>(s0);
        oc[1] += static_cast<float>(s1);
        oc[2] += static_cast<float>(s2);
      }
    }
    for (int c = 0; c < cells(); ++c) {
      o[3 * c] *= inv_count_[c];
      o[3 * c + 1] *= inv_count_[c];
      o[3 * c + 2] *= inv_count_[c];
    }
    for (std::size_t i = 0; i < empty_cells_.size(); ++i) {
      const cv::Point src = empty_source_[i];
      const std::uint8_t* px = image.ptr<std::uint8_t>(src.y) + 3 * src.x;
      float* oc = o + 3 * empty_cells_[i];
      oc[0] = px[0];
      oc[1] = px[1];
      oc[2] = px[2];
    }
  }
  return true;
}

bool Retina::inverse(const cv::Mat& map, cv::Mat& out) const noexcept {
  const int cn = map.channels();
  if (map.rows != rings_total() || map.cols != sectors_ || (cn != 1 && cn != 3) ||
      (map.depth() != CV_32F && map.depth() != CV_8U) || !map.isContinuous()) {
    return false;
  }
  out.create(height_px_, width_px_, map.type());
  const std::size_t n = static_cast<std::size_t>(width_px_) * height_px_;
  if (map.depth() == CV_32F) {
    const float* m = map.ptr<float>();
    float* o = out.ptr<float>();
    for (std::size_t i = 0; i < n; ++i) {
      for (int k = 0; k < cn; ++k) o[cn * i + k] = m[cn * cell_of_pixel_[i] + k];
    }
  } else {
    const std::uint8_t* m = map.ptr<std::uint8_t>();
    std::uint8_t* o = out.ptr<std::uint8_t>();
    for (std::size_t i = 0; i < n; ++i) {
      for (int k = 0; k < cn; ++k) o[cn * i + k] = m[cn * cell_of_pixel_[i] + k];
    }
  }
  return true;
}

void derivative_xi(const cv::Mat& map, cv::Mat& d_xi) {
  CV_Assert(map.type() == CV_32FC1);
  d_xi.create(map.size(), CV_32FC1);
  const int rings = map.rows;
  for (int r = 0; r < rings; ++r) {
    const int lo = std::max(0, r - 1);
    const int hi = std::min(rings - 1, r + 1);
    const float scale = hi > lo ? 1.0f / static_cast<float>(hi - lo) : 0.0f;
    const float* a = map.ptr<float>(lo);
    const float* b = map.ptr<float>(hi);
    float* o = d_xi.ptr<float>(r);
    for (int s = 0; s < map.cols; ++s) o[s] = (b[s] - a[s]) * scale;
  }
}

void derivative_eta(const cv::Mat& map, cv::Mat& d_eta) {
  CV_Assert(map.type() == CV_32FC1);
  d_eta.create(map.size(), CV_32FC1);
  const int sectors = map.cols;
  for (int r = 0; r < map.rows; ++r) {
    const float* m = map.ptr<float>(r);
    float* o = d_eta.ptr<float>(r);
    for (int s = 0; s < sectors; ++s) {
      // eta is periodic: sector S-1 neighbours sector 0.
      o[s] = 0.5f * (m[(s + 1) % sectors] - m[(s + sectors - 1) % sectors]);
    }
  }
}

namespace {

// cos and sin of each sector's centre angle, per sector count. std::map nodes do not move, so a
// table handed out stays valid while others are added.
const std::vector<double>& cos_sin_table(int sectors, double alpha) {
  static std::mutex mutex;
  static std::map<int, std::vector<double>> tables;
  std::lock_guard lock(mutex);
  auto [it, added] = tables.try_emplace(sectors);
  if (added) {
    it->second.resize(2 * static_cast<std::size_t>(sectors));
    for (int s = 0; s < sectors; ++s) {
      const double theta = (s + 0.5) / alpha;
      it->second[2 * s] = std::cos(theta);
      it->second[2 * s + 1] = std::sin(theta);
    }
  }
  return it->second;
}

}  // namespace

void gradient_xy(const Retina& retina, const cv::Mat& map, cv::Mat& d_x, cv::Mat& d_y) {
  CV_Assert(map.type() == CV_32FC1 && map.size() == retina.map_size());
  d_x.create(map.size(), CV_32FC1);
  d_y.create(map.size(), CV_32FC1);
  const int rings = map.rows;
  const int sectors = map.cols;
  const double alpha = sectors / kTwoPi;  // eq. 4.1: alpha = eta_max / (2 pi)
  // cos(theta) and sin(theta) depend on the sector only: one table per call rather than two trig
  // calls per cell, which were most of the cost of zdf (two gradients a frame) and optical_flow.
  // Shared by every thread and retina with this sector count: made once, by whoever first asks.
  const std::vector<double>& cos_sin = cos_sin_table(sectors, alpha);

  for (int r = 0; r < rings; ++r) {
    // dI/drho by central differences between ring centres. For logarithmic rings
    // rho_{r+1} - rho_{r-1} = rho (k - 1/k) ~ 2 rho ln k, i.e. eq. 4.13's rho_min k^xi ln k per
    // unit xi; differencing in rho also stays exact across the fovea / periphery seam.
    const int lo = std::max(0, r - 1);
    const int hi = std::min(rings - 1, r + 1);
    const double drho = retina.ring_centre_rho_px(hi) - retina.ring_centre_rho_px(lo);
    const double rho = retina.ring_centre_rho_px(r);
    const float* a = map.ptr<float>(lo);
    const float* b = map.ptr<float>(hi);
    const float* m = map.ptr<float>(r);
    float* ox = d_x.ptr<float>(r);
    float* oy = d_y.ptr<float>(r);
    const double inv_drho = 1.0 / drho;
    const double alpha_over_rho = alpha / rho;
    for (int s = 0; s < sectors; ++s) {
      const double di_drho = (b[s] - a[s]) * inv_drho;
      // eta is periodic: sector S-1 neighbours sector 0.
      const int next = s + 1 < sectors ? s + 1 : 0;
      const int prev = s > 0 ? s - 1 : sectors - 1;
      const double di_dtheta_over_rho = 0.5 * (m[next] - m[prev]) * alpha_over_rho;
      const double c = cos_sin[2 * s], sn = cos_sin[2 * s + 1];
      ox[s] = static_cast<float>(c * di_drho - sn * di_dtheta_over_rho);
      oy[s] = static_cast<float>(sn * di_drho + c * di_dtheta_over_rho);
    }
  }
}

}  // namespace fovea::logpolar
