// ifit_shell: line assembly with the protocol's limits, words, the command
// table; and the device's replies to lines at the edges of those limits.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "../test_device/board_harness.h"
#include "ifit_shell.h"

using namespace board;

namespace {

// Feeds a whole string; returns the result of every `\n`.
std::vector<uint8_t> feed(ifit_shell *sh, const std::string &s) {
  std::vector<uint8_t> results;
  for (char c : s) {
    const uint8_t r = ifit_shell_byte(sh, static_cast<uint8_t>(c));
    if (c == '\n') results.push_back(r);
    else EXPECT_EQ(r, IFIT_SHELL_NONE);
  }
  return results;
}

std::vector<std::string> split(ifit_shell *sh) {
  const uint8_t count = ifit_shell_split(sh);
  std::vector<std::string> out;
  const char *w = ifit_shell_first(sh);
  for (uint8_t i = 0; i < count && i < IFIT_SHELL_MAX_WORDS; i++) {
    out.push_back(w);
    if (i + 1 < count) w = ifit_shell_next(w);
  }
  if (count > IFIT_SHELL_MAX_WORDS) out.push_back("<too many>");
  return out;
}

}  // namespace

TEST(ShellLine, AssemblesLinesAndIgnoresCarriageReturns) {
  ifit_shell sh;
  ifit_shell_init(&sh);
  EXPECT_EQ(feed(&sh, "ping\r\n"), std::vector<uint8_t>{IFIT_SHELL_LINE});
  EXPECT_STREQ(sh.buf, "ping");
  EXPECT_EQ(feed(&sh, "\n"), std::vector<uint8_t>{IFIT_SHELL_NONE});  // empty: ignored
  EXPECT_EQ(feed(&sh, "\r\r\n"), std::vector<uint8_t>{IFIT_SHELL_NONE});
  EXPECT_EQ(feed(&sh, "a\rb\n"), std::vector<uint8_t>{IFIT_SHELL_LINE});
  EXPECT_STREQ(sh.buf, "ab");
}

TEST(ShellLine, LimitIs160CharactersBeforeTheNewline) {
  ifit_shell sh;
  ifit_shell_init(&sh);
  EXPECT_EQ(feed(&sh, std::string(160, 'x') + "\n"), std::vector<uint8_t>{IFIT_SHELL_LINE});
  EXPECT_EQ(std::string(sh.buf).size(), 160u);
  EXPECT_EQ(feed(&sh, std::string(161, 'x') + "\n"), std::vector<uint8_t>{IFIT_SHELL_TOO_LONG});
  EXPECT_EQ(feed(&sh, std::string(5000, 'x') + "\n"), std::vector<uint8_t>{IFIT_SHELL_TOO_LONG});
  // \r does not count; the next line is whole again
  EXPECT_EQ(feed(&sh, std::string(160, 'x') + "\r\r\n"), std::vector<uint8_t>{IFIT_SHELL_LINE});
  EXPECT_EQ(feed(&sh, "ping\n"), std::vector<uint8_t>{IFIT_SHELL_LINE});
  EXPECT_STREQ(sh.buf, "ping");
}

TEST(ShellLine, BadBytesSpoilTheWholeLine) {
  ifit_shell sh;
  ifit_shell_init(&sh);
  for (int c = 0; c < 256; c++) {
    if (c == '\n' || c == '\r' || c == '\t' || (c >= 0x20 && c <= 0x7E)) continue;
    std::string line = "pi";
    line += static_cast<char>(c);
    line += "ng\n";
    EXPECT_EQ(feed(&sh, line), std::vector<uint8_t>{IFIT_SHELL_BAD_CHAR}) << c;
  }
  EXPECT_EQ(feed(&sh, "caf\xc3\xa9\n"), std::vector<uint8_t>{IFIT_SHELL_BAD_CHAR});  // UTF-8
  // too long wins over a bad byte, wherever the bad byte is
  EXPECT_EQ(feed(&sh, "\x01" + std::string(200, 'x') + "\n"), std::vector<uint8_t>{IFIT_SHELL_TOO_LONG});
  EXPECT_EQ(feed(&sh, std::string(200, 'x') + "\x01\n"), std::vector<uint8_t>{IFIT_SHELL_TOO_LONG});
  EXPECT_EQ(feed(&sh, "ok\n"), std::vector<uint8_t>{IFIT_SHELL_LINE});
}

TEST(ShellLine, TabsAreSpacesAndWordsSplitOnRuns) {
  ifit_shell sh;
  ifit_shell_init(&sh);
  feed(&sh, "  cal\t\tstart   full \t 10  \n");
  EXPECT_EQ(split(&sh), (std::vector<std::string>{"cal", "start", "full", "10"}));
  feed(&sh, "    \n");
  feed(&sh, " \t x\n");
  EXPECT_EQ(split(&sh), std::vector<std::string>{"x"});
  std::string fourteen, fifteen;
  for (int i = 0; i < 14; i++) fourteen += "w ";
  feed(&sh, fourteen + "\n");
  EXPECT_EQ(split(&sh).size(), 14u);
  fifteen = fourteen + "w";
  feed(&sh, fifteen + "\n");
  EXPECT_EQ(split(&sh).back(), "<too many>");
}

TEST(ShellCommands, FindsNamesAndArgumentStarts) {
  ifit_shell sh;
  ifit_shell_init(&sh);
  struct Case {
    const char *line;
    uint8_t id;
    uint8_t name_words;
  } cases[] = {
      {"ping", IFIT_CMD_PING, 1},          {"cal start full", IFIT_CMD_CAL_START, 2},
      {"cal set x", IFIT_CMD_CAL_SET, 2},  {"config mag_fs 2", IFIT_CMD_CONFIG, 1},
      {"config", IFIT_CMD_CONFIG, 1},      {"feed 1 2 3", IFIT_CMD_FEED, 1},
      {"stop", IFIT_CMD_STOP, 1},          {"cal", IFIT_CMD_NONE, 0},
      {"cal starts", IFIT_CMD_NONE, 0},    {"Ping", IFIT_CMD_NONE, 0},
      {"start", IFIT_CMD_NONE, 0},         {"pings", IFIT_CMD_NONE, 0},
  };
  for (const Case &c : cases) {
    feed(&sh, std::string(c.line) + "\n");
    const uint8_t count = ifit_shell_split(&sh);
    uint8_t nw = 99;
    EXPECT_EQ(ifit_shell_find(&sh, count, &nw), c.id) << c.line;
    EXPECT_EQ(nw, c.name_words) << c.line;
  }
  EXPECT_EQ(ifit_shell_usage(IFIT_SHELL_USAGE_ROWS), nullptr);
  EXPECT_STREQ(ifit_shell_err_name(IFIT_ERR_COUNT), "unknown");
  EXPECT_STREQ(ifit_shell_err_message(200), "unknown");
}

TEST(ShellDevice, LineErrorsAreAnsweredOnceAndChangeNothing) {
  Board b;
  b.take();
  EXPECT_EQ(err_code(last(b.cmd(std::string(161, 'p')))), "line_too_long");
  EXPECT_EQ(err_code(last(b.cmd("ping\x7f"))), "bad_char");
  EXPECT_TRUE(b.cmd("").empty());
  EXPECT_TRUE(b.cmd("   \t ").empty());
  EXPECT_EQ(b.cmd("ping\r"), std::vector<std::string>{"ok pong"});
  EXPECT_EQ(err_code(last(b.cmd("PING"))), "unknown_command");
  EXPECT_EQ(err_code(last(b.cmd("cal"))), "unknown_command");
  EXPECT_EQ(err_code(last(b.cmd("cal frobnicate"))), "unknown_command");
  EXPECT_EQ(err_code(last(b.cmd("ping 1"))), "bad_args");
  // 15 words: more than any command takes
  EXPECT_EQ(err_code(last(b.cmd("cal set sphere 2 4e-4 0 0 4e-4 0 4e-4 100 -50 25 2500 1"))), "bad_args");
  EXPECT_EQ(err_code(last(b.cmd("x x x x x x x x x x x x x x x x"))), "unknown_command");
  // a 160-character command line works
  std::string padded = "ping" + std::string(156, ' ');
  EXPECT_EQ(b.cmd(padded), std::vector<std::string>{"ok pong"});
}

TEST(ShellDevice, ManyLinesInOneWriteAreEachAnswered) {
  Board b;
  b.take();
  b.bytes("ping\nping\r\n\nhelp x\ncal status\n");
  const auto lines = b.take();
  ASSERT_EQ(lines.size(), 4u);
  EXPECT_EQ(lines[0], "ok pong");
  EXPECT_EQ(lines[1], "ok pong");
  EXPECT_EQ(err_code(lines[2]), "bad_args");
  EXPECT_EQ(lines[3], "ok state=idle n=0 cov=0.0000 res=- model=auto gated=0");
}

TEST(ShellDevice, CalStartArgumentsInTheirOrder) {
  Board b;
  b.take();
  const struct {
    const char *line;
    const char *reply;
  } ok[] = {
      {"cal start", "ok collecting model=auto target=0 source=sensor"},
      {"cal start sphere", "ok collecting model=sphere target=0 source=sensor"},
      {"cal start 500", "ok collecting model=auto target=500 source=sensor"},
      {"cal start host", "ok collecting model=auto target=0 source=host"},
      {"cal start planar 65535 host", "ok collecting model=planar target=65535 source=host"},
      {"cal start axis host", "ok collecting model=axis target=0 source=host"},
  };
  for (const auto &c : ok) {
    EXPECT_EQ(last(b.cmd(c.line)), c.reply) << c.line;
    EXPECT_EQ(err_code(last(b.cmd(c.line))), "busy") << c.line;
    b.cmd("cal stop");
  }
  const char *bad[] = {"cal start 100 full", "cal start host 100", "cal start full full",
                       "cal start 65536", "cal start -1", "cal start ellipse", "cal start full 10 host x",
                       "cal start HOST", "cal start 1.5"};
  for (const char *line : bad) EXPECT_EQ(err_code(last(b.cmd(line))), "bad_args") << line;
}

TEST(ShellDevice, FeedArgumentsAreInt16) {
  Board b;
  b.take();
  ASSERT_EQ(last(b.cmd("cal start host")).rfind("ok", 0), 0u);
  EXPECT_EQ(last(b.cmd("feed -32768 32767 0")), "ok n=1");
  const char *bad[] = {"feed", "feed 1 2", "feed 1 2 3 4", "feed 32768 0 0", "feed 0 -32769 0",
                       "feed 1.0 2 3", "feed a b c", "feed 1e2 0 0"};
  for (const char *line : bad) EXPECT_EQ(err_code(last(b.cmd(line))), "bad_args") << line;
  EXPECT_EQ(last(b.cmd("cal sums")), "ok n=1");
}
