#include "index.hpp"

int main(int argc, char** argv) { return vpr::tools::RunIndex(argc, argv); }
