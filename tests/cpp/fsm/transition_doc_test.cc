// docs/fsm.md's transition table is the code's table, rendered: they cannot drift apart.
#include <gtest/gtest.h>

#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "transition_table.h"

namespace g1::fsm {
namespace {

std::string Render(const Transition& t) {
  switch (t.outcome) {
    case Outcome::kTransition:
      return std::string(StateName(t.to)) + (t.guard == Guard::kFreshState ? " (guard)" : "");
    case Outcome::kNoChange: return "-";
    case Outcome::kRefused: return "refused";
    case Outcome::kStartFastExit: return "exit ramp";
    case Outcome::kCancelFastExit: return "cancel exit ramp";
  }
  return "?";
}

std::vector<std::string> Cells(const std::string& row) {
  std::vector<std::string> cells;
  std::stringstream ss(row);
  std::string cell;
  std::getline(ss, cell, '|');  // before the first bar
  while (std::getline(ss, cell, '|')) {
    const size_t a = cell.find_first_not_of(' ');
    const size_t b = cell.find_last_not_of(' ');
    cells.push_back(a == std::string::npos ? "" : cell.substr(a, b - a + 1));
  }
  if (!cells.empty() && cells.back().empty()) cells.pop_back();
  return cells;
}

TEST(TransitionTable, DocsTableEqualsTheCodeTable) {
  std::ifstream in(G1_FSM_DOC);
  ASSERT_TRUE(in) << "cannot read " << G1_FSM_DOC;
  std::map<std::string, std::vector<std::string>> rows;
  std::string line;
  bool in_section = false;
  while (std::getline(in, line)) {
    if (line.rfind("## ", 0) == 0) in_section = line == "## Transitions";
    if (!in_section || line.rfind("| ", 0) != 0) continue;
    const std::vector<std::string> cells = Cells(line);
    if (!cells.empty()) rows[cells[0]] = cells;
  }
  const Event columns[] = {Event::kRequestPassive, Event::kRequestStand, Event::kRequestPolicy,
                           Event::kRequestFastEnter, Event::kRequestFastLeave, Event::kEstop,
                           Event::kFault};
  for (FsmState s : kAllStates) {
    ASSERT_TRUE(rows.count(StateName(s))) << "docs/fsm.md has no row for " << StateName(s);
    const std::vector<std::string>& cells = rows[StateName(s)];
    ASSERT_EQ(cells.size(), 1 + std::size(columns)) << StateName(s);
    for (size_t c = 0; c < std::size(columns); ++c) {
      EXPECT_EQ(cells[c + 1], Render(LookupTransition(s, columns[c])))
          << StateName(s) << " / " << EventName(columns[c]);
    }
  }
}

}  // namespace
}  // namespace g1::fsm
