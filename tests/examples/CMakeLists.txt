# The examples of docs/api.md, compiled and run: the documentation cannot drift from the API.
add_executable(example_one_flight "${PROJECT_SOURCE_DIR}/docs/examples/one_flight.cpp")
target_link_libraries(example_one_flight PRIVATE icestab_sim icestab_warnings)
add_test(NAME Examples.OneFlight COMMAND example_one_flight
         WORKING_DIRECTORY "${PROJECT_SOURCE_DIR}")

add_executable(example_one_campaign "${PROJECT_SOURCE_DIR}/docs/examples/one_campaign.cpp")
target_link_libraries(example_one_campaign PRIVATE icestab_campaign icestab_warnings)
add_test(NAME Examples.OneCampaign
         COMMAND sh -c "d=$(mktemp -d) && $<TARGET_FILE:example_one_campaign> \"$d/store\"; rc=$?; rm -rf \"$d\"; exit $rc"
         WORKING_DIRECTORY "${PROJECT_SOURCE_DIR}")

# docs/api.md shows each example file verbatim.
icestab_add_test(NAME examples_doc_test SOURCES examples_doc_test.cpp LIBS icestab_common)
