// Fuzz target 'cue_spec': --cue strings (formats/cues.md sec. 2). A spec the parser accepts must
// parse again from its canonical form (what headers record) to the same cue.
#include "fuzz_target.hpp"

#include <vpr/cues/cue_spec.hpp>

VPR_FUZZ_TARGET(cue_spec) {
  using namespace vpr::cues;
  const CueSpec spec = parse_cue_spec(vpr::fuzz::as_text(data));
  const std::uint32_t weight = spec.weight.value_or(1);
  const Mode mode = spec.mode.value_or(Mode::weighted);
  CueSpec back;
  try {
    back = parse_cue_spec(spec.canonical(weight, mode));
  } catch (const vpr::Error& e) {
    vpr::fuzz::fail(std::string("target cue_spec: the canonical form of an accepted spec is refused: ") + e.what());
  }
  vpr::fuzz::check(back.kind == spec.kind && back.name == spec.name && back.bits() == spec.bits() &&
                       back.params() == spec.params() && back.weight == weight &&
                       back.mode.value_or(Mode::append) == mode,
                   "target cue_spec: the canonical form parses to another cue");
}
