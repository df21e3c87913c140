// The model every build starts with: a view over the generated tables in flash.
#include "default_model_tables.h"
#include "rig/model.hpp"

namespace rig {

const Model& default_model() {
  static const Model model(&default_model_tables);
  return model;
}

}  // namespace rig
