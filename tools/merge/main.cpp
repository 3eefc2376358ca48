#include "merge.hpp"

int main(int argc, char** argv) { return vpr::tools::RunMerge(argc, argv); }
