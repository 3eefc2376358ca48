// vpr-groundtruth: native ground truth -> the ground-truth TSV (docs/vpr-groundtruth.md).
#include "groundtruth.hpp"

#include <filesystem>

#include <vpr/cli/tool.hpp>
#include <vpr/core/error.hpp>
#include <vpr/eval/ground_truth.hpp>
#include <vpr/io/byte_io.hpp>

namespace vpr::tools {

int RunGroundtruth(int argc, char** argv) {
  cli::Tool tool("vpr-groundtruth",
                 "Convert a dataset's ground truth from its native form into the ground-truth TSV\n"
                 "(formats/ground-truth.md), and optionally the image lists vpr-extract reads.");
  std::string form, input, list_out, queries_out, query_names, reference_names;
  bool drop_out_of_range = false;
  eval::NameStyle style;
  eval::KittiOptions kitti;
  int views = 5;
  bool suffix_given = false;
  auto& app = tool.app();
  app.add_option("form", form, "oxford, paris, holidays, zubud, groups, pairs, kitti-poses")
      ->required()
      ->check(CLI::IsMember(std::vector<std::string>(std::begin(eval::kNativeForms), std::end(eval::kNativeForms))));
  app.add_option("input", input, "the native file ('-' = stdin; a folder for oxford and paris)")->required();
  app.add_option("--prefix", style.prefix, "put this before every image name (e.g. 'jpg/')");
  app.add_option("--suffix", style.suffix, "put this after every image name (default: .jpg for oxford and paris)")
      ->each([&](const std::string&) { suffix_given = true; });
  app.add_option("--views", views, "zubud: views per object")->capture_default_str();
  app.add_option("--every", kitti.every, "kitti-poses: process every N-th frame")->capture_default_str();
  app.add_option("--min-gap", kitti.min_gap, "kitti-poses: no pair closer than N frames")->capture_default_str();
  app.add_option("--max-distance", kitti.max_distance, "kitti-poses: metres between camera centres")
      ->capture_default_str();
  app.add_option("--max-angle", kitti.max_angle, "kitti-poses: radians of relative rotation")->capture_default_str();
  app.add_option("--frame-pattern", kitti.frame_pattern, "kitti-poses: frame name from its index (printf %d)")
      ->capture_default_str();
  app.add_option("--query-names", query_names,
                 "pairs with indices (VPR-Bench): a line's first field is a 0-based index into LIST, an image list as "
                 "vpr-extract reads it ('-' = stdin) or a folder (its files sorted by name, e.g. query/)")
      ->option_text("LIST");
  app.add_option("--reference-names", reference_names,
                 "pairs with indices: the other fields index LIST (as --query-names, e.g. ref/)")
      ->option_text("LIST");
  app.add_flag("--drop-out-of-range", drop_out_of_range,
               "pairs with indices: drop indices beyond the lists (counted, warned) instead of failing");
  app.add_option("--list-out", list_out, "write every image the ground truth names, sorted, one per line");
  app.add_option("--queries-out", queries_out, "write the queries, in order, one per line");
  app.add_option("-o,--output", tool.common().output, "ground-truth TSV ('-' = stdout)")->capture_default_str();

  return tool.run(argc, argv, [&] {
    const bool indexed = !query_names.empty() || !reference_names.empty();
    if (indexed) {
      if (form != "pairs") throw UsageError("--query-names and --reference-names apply to the pairs form only");
      if (query_names.empty() || reference_names.empty())
        throw UsageError("index lists need both --query-names and --reference-names");
      if (!style.prefix.empty() || suffix_given)
        throw UsageError(
            "--prefix/--suffix do not apply with --query-names/--reference-names (the lists hold the image names)");
    } else if (drop_out_of_range) {
      throw UsageError("--drop-out-of-range needs --query-names and --reference-names");
    }
    if (io::is_std_stream(input) && (form == "oxford" || form == "paris"))
      throw UsageError(form + " reads a gt_files folder, not stdin");
    if (static_cast<int>(io::is_std_stream(input)) + static_cast<int>(io::is_std_stream(query_names)) +
            static_cast<int>(io::is_std_stream(reference_names)) >
        1)
      throw UsageError(
          "stdin ('-') can be read once: give at most one of INPUT, --query-names, --reference-names as '-'");
    if (!io::is_std_stream(input) && !std::filesystem::exists(input)) throw IoError(input + ": no such file or folder");
    eval::NativeOptions native{style, suffix_given, views, kitti, nullptr};
    eval::IndexNames lists;
    eval::IndexStats stats;
    if (indexed) {
      lists.query_list = query_names;
      lists.reference_list = reference_names;
      lists.drop_out_of_range = drop_out_of_range;
      for (const auto* path : {&query_names, &reference_names})
        if (!io::is_std_stream(*path) && !std::filesystem::exists(*path))
          throw IoError(*path + ": no such file or folder");
      lists.queries = eval::read_index_names(query_names);
      lists.references = eval::read_index_names(reference_names);
      if (lists.queries.empty()) tool.warn(io::display_name(query_names, false) + ": names no images");
      if (lists.references.empty()) tool.warn(io::display_name(reference_names, false) + ": names no images");
      native.lists = &lists;
    }
    const eval::GroundTruth gt = eval::read_native(form, input, native, &stats);
    if (stats.dropped_queries + stats.dropped_references > 0)
      tool.warn(io::display_name(input, false) + ": dropped " + std::to_string(stats.dropped_queries) +
                " lines whose query index is beyond " + io::display_name(query_names, false) + " (" +
                std::to_string(lists.queries.size()) + " names) and " + std::to_string(stats.dropped_references) +
                " reference indices beyond " + io::display_name(reference_names, false) + " (" +
                std::to_string(lists.references.size()) + " names)");
    std::size_t empty = 0;
    for (const auto& q : gt.queries())
      if (gt.positives(q) == 0) ++empty;
    io::OutputSet outputs;  // all three or none
    if (!list_out.empty()) outputs.write(list_out, eval::name_lines(gt.images()));
    if (!queries_out.empty()) outputs.write(queries_out, eval::name_lines(gt.queries()));
    outputs.write(tool.common().output, eval::ground_truth_tsv(gt));
    outputs.commit();
    tool.info(std::to_string(gt.queries().size()) + " queries, " + std::to_string(gt.total_positives()) +
              " positives, " + std::to_string(gt.pairs()) + " labelled pairs; " + std::to_string(empty) +
              " queries without a positive");
  });
}

}  // namespace vpr::tools
