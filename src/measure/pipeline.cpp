#include "sphered/measure/pipeline.hpp"
