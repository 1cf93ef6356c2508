#include "io/tum_monovo.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <unordered_map>
#include <unordered_set>
#include <utility>

#include <spdlog/spdlog.h>
#include <zip.h>

#include "io/atomic_file.h"
#include "io/camera_file.h"
#include "io/dataset_base.h"
#include "io/image_decode.h"
#include "io/photometric_files.h"
#include "io/text_util.h"

namespace lumaslam::io {

namespace fs = std::filesystem;
using detail::quoteToken;

Result<std::vector<TimesEntry>> parseTimesFile(std::string_view text, const std::string& name) {
  std::vector<TimesEntry> entries;
  std::unordered_map<std::string, int> id_lines;
  std::size_t columns = 0;
  int columns_line = 0;
  for (const auto& line : detail::splitLines(text)) {
    if (detail::isBlankOrComment(line.text)) {
      continue;
    }
    const std::string at = name + ":" + std::to_string(line.number);
    const auto tokens = detail::splitWhitespace(line.text);
    if (tokens.size() != 2 && tokens.size() != 3) {
      return inputError(at + ": expected 'id t_s [exposure_ms]' (2 or 3 columns), got " +
                        std::to_string(tokens.size()) + " columns");
    }
    if (columns == 0) {
      columns = tokens.size();
      columns_line = line.number;
    } else if (tokens.size() != columns) {
      return inputError(at + ": expected " + std::to_string(columns) + " columns like line " +
                        std::to_string(columns_line) + ", got " + std::to_string(tokens.size()));
    }
    TimesEntry e;
    e.id = std::string(tokens[0]);
    e.line = line.number;
    if (!detail::parseSecondsToNs(tokens[1], e.t_ns)) {
      return inputError(at + ": timestamp " + quoteToken(tokens[1]) + " is not a number");
    }
    if (!entries.empty() && e.t_ns <= entries.back().t_ns) {
      return inputError(
          at + ": timestamp " + std::string(tokens[1]) + " s is not after the previous one (" +
          detail::formatNsAsSeconds(entries.back().t_ns) + " s, line " +
          std::to_string(entries.back().line) + "): timestamps must strictly increase");
    }
    if (tokens.size() == 3) {
      double ms = 0.0;
      if (!detail::parseDouble(tokens[2], ms) || !std::isfinite(ms) || ms <= 0.0) {
        return inputError(at + ": exposure " + quoteToken(tokens[2]) +
                          " ms is not a positive number");
      }
      e.exposure_ms = ms;
    }
    const auto [it, inserted] = id_lines.emplace(e.id, line.number);
    if (!inserted) {
      return inputError(at + ": id " + quoteToken(e.id) + " repeats line " +
                        std::to_string(it->second));
    }
    entries.push_back(std::move(e));
  }
  if (entries.empty()) {
    return inputError(name + ": no frames (every line is blank or a comment)");
  }
  return entries;
}

Result<std::vector<TimesEntry>> readTimesFile(const std::string& path) {
  auto text = detail::readTextFile(path);
  if (!text) {
    return tl::unexpected(text.error());
  }
  return parseTimesFile(*text, path);
}

Result<void> writeTimesFile(const std::string& path, const std::vector<TimesEntry>& entries) {
  const bool with_exposure = std::all_of(entries.begin(), entries.end(),
                                         [](const TimesEntry& e) { return e.exposure_ms; });
  std::string out;
  for (const auto& e : entries) {
    out += e.id;
    out += ' ';
    out += detail::formatNsAsSeconds(e.t_ns);
    if (with_exposure) {
      out += ' ';
      detail::appendDouble(out, *e.exposure_ms);
    }
    out += '\n';
  }
  return writeFileAtomic(path, out);
}

namespace {

std::string stemOf(const std::string& file_name) {
  std::string base = file_name;
  const std::size_t slash = base.rfind('/');
  if (slash != std::string::npos) {
    base = base.substr(slash + 1);
  }
  const std::size_t dot = base.rfind('.');
  return dot == std::string::npos ? base : base.substr(0, dot);
}

bool allDigits(const std::string& s) {
  return !s.empty() && s.size() <= 18 &&
         std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

// Maps frame i to an index into `names` (sorted), per the rule in tum_monovo.h.
Result<std::vector<std::size_t>> mapFramesToImages(const std::vector<TimesEntry>& times,
                                                   const std::vector<std::string>& names,
                                                   const std::string& container,
                                                   const std::string& times_path) {
  std::unordered_map<std::string, std::size_t> by_stem;
  std::unordered_map<std::int64_t, std::size_t> by_number;
  std::unordered_set<std::int64_t> ambiguous;
  for (std::size_t i = 0; i < names.size(); ++i) {
    const std::string stem = stemOf(names[i]);
    by_stem.emplace(stem, i);
    if (allDigits(stem)) {
      const std::int64_t v = std::stoll(stem);
      if (!by_number.emplace(v, i).second) {
        ambiguous.insert(v);
      }
    }
  }
  std::vector<std::size_t> map(times.size());
  std::vector<bool> used(names.size(), false);
  std::size_t unresolved = 0;
  const TimesEntry* first_unresolved = nullptr;
  for (std::size_t f = 0; f < times.size(); ++f) {
    std::optional<std::size_t> hit;
    if (auto it = by_stem.find(times[f].id); it != by_stem.end()) {
      hit = it->second;
    } else if (allDigits(times[f].id)) {
      const std::int64_t v = std::stoll(times[f].id);
      if (auto jt = by_number.find(v); jt != by_number.end() && !ambiguous.contains(v)) {
        hit = jt->second;
      }
    }
    if (hit && !used[*hit]) {
      used[*hit] = true;
      map[f] = *hit;
    } else {
      ++unresolved;
      if (first_unresolved == nullptr) {
        first_unresolved = &times[f];
      }
    }
  }

  if (names.size() == times.size()) {
    if (unresolved > 0) {
      spdlog::warn(
          "{}: {} of {} ids in times.txt name no image (first: '{}'); using the {} "
          "images in sorted name order",
          container, unresolved, times.size(), first_unresolved->id, names.size());
      for (std::size_t f = 0; f < times.size(); ++f) {
        map[f] = f;
      }
    }
    return map;
  }
  std::string msg = container + ": " + times_path + " lists " + std::to_string(times.size()) +
                    " frames but " + container + " holds " + std::to_string(names.size()) +
                    " images";
  if (unresolved > 0) {
    msg += "; " + std::to_string(unresolved) + " frames have no image (first: id '" +
           first_unresolved->id + "', " + times_path + ":" +
           std::to_string(first_unresolved->line) + ")";
  } else {
    const auto extra = std::find(used.begin(), used.end(), false) - used.begin();
    msg += "; " + std::to_string(names.size() - times.size()) +
           " images are not in times.txt (first: " + names[static_cast<std::size_t>(extra)] + ")";
  }
  return inputError(msg);
}

// Image container: a folder or a zip archive, read through one reusable buffer.
class ImageSource {
 public:
  ImageSource() = default;
  ImageSource(const ImageSource&) = delete;
  ImageSource& operator=(const ImageSource&) = delete;
  ImageSource(ImageSource&&) = delete;
  ImageSource& operator=(ImageSource&&) = delete;
  virtual ~ImageSource() = default;
  [[nodiscard]] virtual const std::vector<std::string>& names() const = 0;
  // Loads image `index` (into names()) into the decoder's buffer.
  virtual Result<void> read(std::size_t index, detail::GreyDecoder& decoder) = 0;
  // For messages: "<dir>/images/00001.png" or "<dir>/images.zip:00001.png".
  [[nodiscard]] virtual std::string describe(std::size_t index) const = 0;
};

class FolderSource final : public ImageSource {
 public:
  static Result<std::unique_ptr<FolderSource>> open(const std::string& dir) {
    auto src = std::make_unique<FolderSource>();
    std::error_code ec;
    for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
      const std::string name = it->path().filename().string();
      if (it->is_regular_file(ec) && detail::hasImageExtension(name)) {
        src->names_.push_back(name);
      }
    }
    if (ec) {
      return inputError(dir + ": cannot list: " + ec.message());
    }
    std::sort(src->names_.begin(), src->names_.end());
    src->paths_.reserve(src->names_.size());
    for (const auto& n : src->names_) {
      src->paths_.push_back(dir);  // built once: no allocation per frame
      src->paths_.back().append("/").append(n);
    }
    return src;
  }
  [[nodiscard]] const std::vector<std::string>& names() const override { return names_; }
  Result<void> read(std::size_t index, detail::GreyDecoder& decoder) override {
    return decoder.readFile(paths_[index]);
  }
  [[nodiscard]] std::string describe(std::size_t index) const override { return paths_[index]; }

 private:
  std::vector<std::string> names_;
  std::vector<std::string> paths_;
};

class ZipSource final : public ImageSource {
 public:
  explicit ZipSource(std::string path) : path_(std::move(path)) {}
  ZipSource(const ZipSource&) = delete;
  ZipSource& operator=(const ZipSource&) = delete;
  ZipSource(ZipSource&&) = delete;
  ZipSource& operator=(ZipSource&&) = delete;
  ~ZipSource() override {
    if (zip_ != nullptr) {
      zip_discard(zip_);  // read-only: nothing to write back
    }
  }

  static Result<std::unique_ptr<ZipSource>> open(const std::string& path) {
    auto src = std::make_unique<ZipSource>(path);
    int err = 0;
    src->zip_ = zip_open(path.c_str(), ZIP_RDONLY, &err);
    if (src->zip_ == nullptr) {
      zip_error_t ze;
      zip_error_init_with_code(&ze, err);
      std::string msg = path + ": cannot open zip: " + zip_error_strerror(&ze);
      zip_error_fini(&ze);
      return inputError(msg);
    }
    const zip_int64_t n = zip_get_num_entries(src->zip_, 0);
    struct Entry {
      std::string name;
      zip_uint64_t index;
      zip_uint64_t size;
    };
    std::vector<Entry> entries;
    for (zip_int64_t i = 0; i < n; ++i) {
      zip_stat_t st;
      zip_stat_init(&st);
      if (zip_stat_index(src->zip_, static_cast<zip_uint64_t>(i), 0, &st) != 0 ||
          (st.valid & ZIP_STAT_NAME) == 0) {
        return inputError(path + ": cannot read entry " + std::to_string(i) + ": " +
                          zip_strerror(src->zip_));
      }
      std::string name = st.name;
      if (name.empty() || name.back() == '/' || !detail::hasImageExtension(name)) {
        continue;  // directories and non-image entries
      }
      entries.push_back({std::move(name), static_cast<zip_uint64_t>(i), st.size});
    }
    std::sort(entries.begin(), entries.end(),
              [](const Entry& a, const Entry& b) { return a.name < b.name; });
    for (auto& e : entries) {
      src->names_.push_back(std::move(e.name));
      src->indices_.push_back(e.index);
      src->sizes_.push_back(e.size);
    }
    return src;
  }

  [[nodiscard]] const std::vector<std::string>& names() const override { return names_; }
  Result<void> read(std::size_t index, detail::GreyDecoder& decoder) override {
    const zip_uint64_t size = sizes_[index];
    unsigned char* buf = decoder.reserve(static_cast<std::size_t>(size));
    zip_file_t* f = zip_fopen_index(zip_, indices_[index], 0);
    if (f == nullptr) {
      return inputError(describe(index) + ": cannot open entry: " + zip_strerror(zip_));
    }
    const zip_int64_t got = zip_fread(f, buf, size);
    std::string err = got < 0 ? zip_file_strerror(f) : "";
    zip_fclose(f);
    if (got < 0 || static_cast<zip_uint64_t>(got) != size) {
      return inputError(describe(index) +
                        ": cannot read entry: " + (got < 0 ? err : std::string("short read")));
    }
    decoder.setSize(static_cast<std::size_t>(size));
    return ok();
  }
  [[nodiscard]] std::string describe(std::size_t index) const override {
    return path_ + ":" + names_[index];
  }

 private:
  std::string path_;
  zip_t* zip_ = nullptr;
  std::vector<std::string> names_;
  std::vector<zip_uint64_t> indices_;
  std::vector<zip_uint64_t> sizes_;
};

// Thread-safety: thread-bound (see Dataset).
class TumMonoVoDataset final : public detail::DatasetBase {
 public:
  [[nodiscard]] DatasetFormat format() const override { return DatasetFormat::TumMonoVo; }

  Result<void> loadImage(std::size_t i, ImageView<std::uint8_t> dst) override {
    if (auto r = checkLoadArguments(i, dst); !r) {
      return r;
    }
    const std::size_t index = image_of_frame_[i];
    if (auto r = source_->read(index, decoder_); !r) {
      return r;
    }
    if (auto r = decoder_.decode(source_->describe(index), dst); !r) {
      return r;
    }
    return ok();
  }

  static Result<std::unique_ptr<Dataset>> open(const std::string& path) {
    auto ds = std::make_unique<TumMonoVoDataset>();
    ds->path_ = path;
    const std::string times_path = path + "/times.txt";
    const std::string camera_path = path + "/camera.txt";
    std::error_code ec;
    for (const auto* p : {&times_path, &camera_path}) {
      if (!fs::is_regular_file(*p, ec)) {
        return inputError(*p + ": missing (a TUM monoVO folder has times.txt and camera.txt)");
      }
    }
    auto camera = readCameraFile(camera_path);
    if (!camera) {
      return tl::unexpected(camera.error());
    }
    ds->camera_ = std::move(*camera);
    auto times = readTimesFile(times_path);
    if (!times) {
      return tl::unexpected(times.error());
    }

    const std::string images_dir = path + "/images";
    const std::string images_zip = path + "/images.zip";
    std::string container;
    if (fs::is_directory(images_dir, ec)) {
      auto src = FolderSource::open(images_dir);
      if (!src) {
        return tl::unexpected(src.error());
      }
      ds->source_ = std::move(*src);
      container = images_dir;
    } else if (fs::is_regular_file(images_zip, ec)) {
      auto src = ZipSource::open(images_zip);
      if (!src) {
        return tl::unexpected(src.error());
      }
      ds->source_ = std::move(*src);
      container = images_zip;
    } else {
      return inputError(path + ": no images/ folder and no images.zip");
    }
    auto map = mapFramesToImages(*times, ds->source_->names(), container, times_path);
    if (!map) {
      return tl::unexpected(map.error());
    }
    ds->image_of_frame_ = std::move(*map);
    ds->frames_.reserve(times->size());
    for (std::size_t f = 0; f < times->size(); ++f) {
      const TimesEntry& e = (*times)[f];
      DatasetFrame fr;
      fr.t_ns = e.t_ns;
      fr.exposure_known = e.exposure_ms.has_value();
      fr.exposure_us = e.exposure_ms.value_or(0.0) * 1000.0;
      fr.name = ds->source_->names()[ds->image_of_frame_[f]];
      ds->frames_.push_back(std::move(fr));
    }

    const std::string pcalib_path = path + "/pcalib.txt";
    if (fs::exists(pcalib_path, ec)) {
      auto g = readPcalib(pcalib_path);
      if (!g) {
        return tl::unexpected(g.error());
      }
      ds->photometric_.inverse_response = *g;
    }
    const std::string vignette_path = path + "/vignette.png";
    if (fs::exists(vignette_path, ec)) {
      auto v = readVignette(vignette_path, ds->camera_.width, ds->camera_.height);
      if (!v) {
        return tl::unexpected(v.error());
      }
      ds->photometric_.vignette = std::move(*v);
    }

    // The first image must decode at the size camera.txt gives: fail now, not at frame 1.
    ImageU8 probe(ds->camera_.width, ds->camera_.height);
    if (auto r = ds->loadImage(0, probe.view()); !r) {
      return tl::unexpected(
          Error{r.error().kind, r.error().message + " (checked against " + camera_path + ")"});
    }
    return std::unique_ptr<Dataset>(std::move(ds));
  }

 private:
  std::vector<std::size_t> image_of_frame_;
  std::unique_ptr<ImageSource> source_;
  detail::GreyDecoder decoder_;
};

}  // namespace

Result<std::unique_ptr<Dataset>> openTumMonoVo(const std::string& path) {
  return TumMonoVoDataset::open(path);
}

}  // namespace lumaslam::io
