#include "query.hpp"

int main(int argc, char** argv) { return vpr::tools::RunQuery(argc, argv); }
