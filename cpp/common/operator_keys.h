// The one key scheme of the two programs an operator types into, so that a key typed in the
// wrong terminal (or the g1_sim viewer window) can never act: g1_fsm (the robot's commands)
// takes lowercase letters, digits, space, the arrows and Esc; g1_sim (the plant's actions:
// resets, pushes, band, viewer) takes only Shift + letter (uppercase). No key is in both
// tables (tests/cpp/fsm/operator_input_test.cc), and each program names the other's keys when
// they are typed into it. X (uppercase) is the one exception in g1_fsm's favour: e-stop, so
// Caps Lock cannot disable it; g1_sim binds no X.
//
// These tables are the --help texts and the README's key tables; the dispatch that acts on
// each key is cpp/fsm/operator_input.cc (KeyToOperatorInput) and cpp/sim/sim_keys.cc
// (KeyToSimAction), tested against these tables.
#pragma once

#include <cstddef>

namespace g1::common {

// Key codes: printable keys are their ASCII value; these are the decoded special keys.
inline constexpr int kKeyEsc = 27;
inline constexpr int kKeyUp = 0x101;
inline constexpr int kKeyDown = 0x102;
inline constexpr int kKeyRight = 0x103;
inline constexpr int kKeyLeft = 0x104;

struct KeyBinding {
  int key;             // the character typed (printable ASCII)
  const char* label;   // how --help writes it
  const char* brief;   // the help line's word for it
  const char* action;  // what it does
};

inline constexpr KeyBinding kFsmKeys[] = {
    {'1', "1", "passive", "PASSIVE (damping; the way out of DAMP)"},
    {'2', "2", "stand", "STAND (to the default pose, then hold)"},
    {'3', "3", "policy", "POLICY (in FAST: ramp back to POLICY)"},
    {'f', "f", "fast", "fast mode on/off (from POLICY)"},
    {'w', "w/Up", "vx+", "forward set point up one step"},
    {'s', "s/Down", "vx-", "forward set point down one step"},
    {'a', "a", "vy+", "lateral set point one step left"},
    {'d', "d", "vy-", "lateral set point one step right"},
    {'q', "q/Left", "yaw+", "yaw-rate set point one step counter-clockwise"},
    {'e', "e/Right", "yaw-", "yaw-rate set point one step clockwise"},
    {' ', "space", "zero", "set point to zero"},
    {'x', "x/X/Esc", "e-stop", "e-stop: DAMP from every state"},
    {'X', "X", "e-stop", "e-stop (also with Caps Lock on)"},
    {'h', "h/?", "help", "print the key help"},
    {'?', "?", "help", "print the key help"},
};

inline constexpr KeyBinding kSimKeys[] = {
    {'S', "S", "stand", "reset standing"},
    {'P', "P", "prone", "reset prone (face down)"},
    {'U', "U", "supine", "reset supine (face up)"},
    {'D', "D", "side", "reset on a side (flanks alternate)"},
    {'R', "R", "fallen", "reset to a random fallen pose"},
    {'I', "I", "push+x", "push +x (forward)"},
    {'K', "K", "push-x", "push -x (backward)"},
    {'J', "J", "push+y", "push +y (left)"},
    {'L', "L", "push-y", "push -y (right)"},
    {'G', "G", "band", "elastic band (gantry) on"},
    {'N', "N", "lower", "band lower"},
    {'M', "M", "band off", "band off"},
    {'C', "C", "follow", "viewer: follow camera on/off"},
    {'O', "O", "contacts", "viewer: contact points on/off"},
    {'V', "V", "forces", "viewer: contact forces on/off"},
    {'Z', "Z", "pause", "pause / resume the physics"},
    {'A', "A", "step", "advance one control period while paused"},
    {'H', "H", "help", "print the key help"},
    {'Q', "Q", "quit", "quit g1_sim"},
};

// The binding of `key` in `table`, or nullptr.
template <int N>
constexpr const KeyBinding* FindKey(const KeyBinding (&table)[N], int key) {
  for (int i = 0; i < N; ++i) {
    if (table[i].key == key) return &table[i];
  }
  return nullptr;
}

// Splits raw terminal bytes into key codes: ESC [ A..D (and ESC O A..D) are arrows, other
// escape sequences are consumed and ignored (so their final letter is never taken for a key),
// a lone ESC (end of the read) is kKeyEsc. Writes at most max_keys codes and returns how many.
inline int DecodeTerminalKeys(const unsigned char* bytes, size_t n, int* keys_out, int max_keys) {
  int count = 0;
  size_t i = 0;
  while (i < n && count < max_keys) {
    const unsigned char c = bytes[i];
    if (c != kKeyEsc) {
      keys_out[count++] = c;
      ++i;
      continue;
    }
    if (i + 1 >= n || (bytes[i + 1] != '[' && bytes[i + 1] != 'O')) {
      keys_out[count++] = kKeyEsc;
      ++i;
      continue;
    }
    // CSI / SS3 sequence: parameters then one final byte in 0x40..0x7e.
    size_t j = i + 2;
    while (j < n && !(bytes[j] >= 0x40 && bytes[j] <= 0x7e)) ++j;
    if (j < n) {
      switch (bytes[j]) {
        case 'A': keys_out[count++] = kKeyUp; break;
        case 'B': keys_out[count++] = kKeyDown; break;
        case 'C': keys_out[count++] = kKeyRight; break;
        case 'D': keys_out[count++] = kKeyLeft; break;
        default: break;
      }
    }
    i = j + 1;
  }
  return count;
}

}  // namespace g1::common
