#include "segment.hpp"

int main(int argc, char** argv) { return vpr::tools::RunSegment(argc, argv); }
