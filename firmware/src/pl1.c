/* pl1.c: the robot's side of PL1 (see pl1.h); the reference is robot/wire_server.py. */
#include "pl1.h"

#define PL1_TIME_NONE ((const uint32_t *)0)

uint16_t pl1_crc16(const char *data, size_t length)
{
    uint16_t crc = 0xFFFFu;
    for (size_t k = 0; k < length; ++k) {
        crc = (uint16_t)(crc ^ (uint16_t)((uint16_t)(uint8_t)data[k] << 8));
        for (uint8_t bit = 0; bit < 8u; ++bit) {
            crc = (crc & 0x8000u) ? (uint16_t)((uint16_t)(crc << 1) ^ 0x1021u)
                                  : (uint16_t)(crc << 1);
        }
    }
    return crc;
}

size_t pl1_format_uint(char *out, uint32_t v)
{
    char digits[10];
    size_t n = 0;
    do {
        digits[n++] = (char)('0' + (char)(v % 10u));
        v /= 10u;
    } while (v != 0u);
    for (size_t k = 0; k < n; ++k) {
        out[k] = digits[n - 1u - k];
    }
    return n;
}

size_t pl1_format_int(char *out, int32_t v)
{
    if (v < 0) {
        out[0] = '-';
        return 1u + pl1_format_uint(out + 1, (uint32_t)0u - (uint32_t)v);
    }
    return pl1_format_uint(out, (uint32_t)v);
}

static const char pl1_hex[] = "0123456789ABCDEF";

size_t pl1_encode(char *out, uint16_t seq, char kind, const int32_t fields[], uint8_t n_fields,
                  const uint32_t *first_unsigned)
{
    size_t n = 0;
    out[n++] = '$';
    out[n++] = 'P';
    out[n++] = 'L';
    out[n++] = '1';
    out[n++] = ',';
    n += pl1_format_uint(out + n, seq);
    out[n++] = ',';
    out[n++] = kind;
    if (first_unsigned != PL1_TIME_NONE) {
        out[n++] = ',';
        n += pl1_format_uint(out + n, *first_unsigned);
    }
    for (uint8_t k = 0; k < n_fields; ++k) {
        out[n++] = ',';
        n += pl1_format_int(out + n, fields[k]);
    }
    const uint16_t crc = pl1_crc16(out + 1, n - 1u);
    out[n++] = '*';
    for (int shift = 12; shift >= 0; shift -= 4) {
        out[n++] = pl1_hex[(crc >> shift) & 0xFu];
    }
    out[n++] = '\n';
    return n;
}

static size_t pl1_refuse(pl1_robot *robot, char *reply, uint16_t seq, int32_t code)
{
    robot->refused++;
    return pl1_encode(reply, seq, 'E', &code, 1u, PL1_TIME_NONE);
}

size_t pl1_refuse_overlong(pl1_robot *robot, char *reply)
{
    return pl1_refuse(robot, reply, 0u, PL1_E_MALFORMED);
}

static void pl1_safe_posture(pl1_robot *robot, const pl1_board *board)
{
    int32_t zero[PL1_MAX_CHANNELS] = {0};
    board->apply_targets_urad(board->context, zero);
    robot->holding_targets = 0u;
}

void pl1_init(pl1_robot *robot, const pl1_board *board)
{
    robot->watchdog_trips = 0u;
    robot->answered = 0u;
    robot->refused = 0u;
    pl1_safe_posture(robot, board);
    robot->last_command_ms = board->time_ms(board->context);
}

int pl1_watchdog(pl1_robot *robot, const pl1_board *board)
{
    const uint32_t now = board->time_ms(board->context);
    if (robot->holding_targets && (uint32_t)(now - robot->last_command_ms) >= PL1_WATCHDOG_MS) {
        pl1_safe_posture(robot, board);
        robot->watchdog_trips++;
        return 1;
    }
    return 0;
}

/* A field: "-?(0|[1-9][0-9]*)", not "-0". Returns 0 if not an integer; *out saturates at
 * ±(PL1_MAX_TARGET_URAD + 1)... far enough beyond every limit to be out of range. */
#define PL1_FIELD_SATURATION 100000000L
static int pl1_parse_field(const char *text, size_t length, int32_t *out)
{
    size_t k = 0;
    int negative = 0;
    if (k < length && text[k] == '-') {
        negative = 1;
        ++k;
    }
    if (k == length || text[k] < '0' || text[k] > '9') {
        return 0;
    }
    if (text[k] == '0' && (k + 1u != length || negative)) {
        return 0; /* leading zero, or "-0" */
    }
    int32_t value = 0;
    for (; k < length; ++k) {
        if (text[k] < '0' || text[k] > '9') {
            return 0;
        }
        if (value < PL1_FIELD_SATURATION) {
            value = value * 10 + (int32_t)(text[k] - '0');
        }
    }
    *out = negative ? -value : value;
    return 1;
}

size_t pl1_answer(pl1_robot *robot, const pl1_board *board, const char *line, size_t length,
                  char *reply)
{
    /* decode_frame: length, line end, printable ASCII, '$', one '*', 4 hex digits, CRC */
    if (length > PL1_MAX_FRAME_BYTES || length == 0u || line[length - 1u] != '\n') {
        return pl1_refuse(robot, reply, 0u, PL1_E_MALFORMED);
    }
    size_t end = length - 1u;
    if (end > 0u && line[end - 1u] == '\r') {
        --end;
    }
    size_t star = 0u;
    unsigned stars = 0u;
    for (size_t k = 0; k < end; ++k) {
        const unsigned char c = (unsigned char)line[k];
        if (c < 0x20u || c > 0x7Eu) {
            return pl1_refuse(robot, reply, 0u, PL1_E_MALFORMED);
        }
        if (c == '*') {
            star = k;
            ++stars;
        }
    }
    if (end == 0u || line[0] != '$' || stars != 1u || end - star != 5u) {
        return pl1_refuse(robot, reply, 0u, PL1_E_MALFORMED);
    }
    uint16_t crc = 0u;
    for (size_t k = star + 1u; k < end; ++k) {
        const char c = line[k];
        uint16_t digit;
        if (c >= '0' && c <= '9') {
            digit = (uint16_t)(c - '0');
        } else if (c >= 'A' && c <= 'F') {
            digit = (uint16_t)(c - 'A' + 10);
        } else {
            return pl1_refuse(robot, reply, 0u, PL1_E_MALFORMED);
        }
        crc = (uint16_t)((uint16_t)(crc << 4) | digit);
    }
    const char *body = line + 1;
    const size_t body_length = star - 1u;
    if (pl1_crc16(body, body_length) != crc) {
        return pl1_refuse(robot, reply, 0u, PL1_E_CHECKSUM);
    }
    /* split at ',': PL1, seq, kind, fields */
    size_t starts[3 + PL1_MAX_CHANNELS + 1];
    size_t lengths[3 + PL1_MAX_CHANNELS + 1];
    size_t n_parts = 0u;
    size_t n_all = 0u; /* parts counted beyond the array too */
    size_t start = 0u;
    for (size_t k = 0; k <= body_length; ++k) {
        if (k == body_length || body[k] == ',') {
            if (n_parts < sizeof starts / sizeof starts[0]) {
                starts[n_parts] = start;
                lengths[n_parts] = k - start;
                ++n_parts;
            }
            ++n_all;
            start = k + 1u;
        }
    }
    if (lengths[0] != 3u || body[0] != 'P' || body[1] != 'L' || body[2] != '1') {
        return pl1_refuse(robot, reply, 0u, PL1_E_MALFORMED);
    }
    /* seq: "(0|[1-9][0-9]{0,4})", below 65536 */
    if (n_all < 3u || lengths[1] == 0u || lengths[1] > 5u ||
        (body[starts[1]] == '0' && lengths[1] != 1u)) {
        return pl1_refuse(robot, reply, 0u, PL1_E_MALFORMED);
    }
    uint32_t seq = 0u;
    for (size_t k = 0; k < lengths[1]; ++k) {
        const char c = body[starts[1] + k];
        if (c < '0' || c > '9') {
            return pl1_refuse(robot, reply, 0u, PL1_E_MALFORMED);
        }
        seq = seq * 10u + (uint32_t)(c - '0');
    }
    if (seq > 65535u) {
        return pl1_refuse(robot, reply, 0u, PL1_E_MALFORMED);
    }
    /* kind: one of the protocol's letters, else "unknown frame kind" (E 3, seq 0) */
    const char kind = lengths[2] == 1u ? body[starts[2]] : '\0';
    if (kind != 'H' && kind != 'I' && kind != 'Q' && kind != 'F' && kind != 'T' && kind != 'S' &&
        kind != 'A' && kind != 'E') {
        return pl1_refuse(robot, reply, 0u, PL1_E_UNKNOWN_KIND);
    }
    /* fields: canonical integers (E 2, seq 0); the ones beyond the array are checked too */
    int32_t fields[PL1_MAX_CHANNELS + 1];
    const size_t n_fields = n_all - 3u;
    {
        size_t index = 0u;
        size_t field_start = starts[2] + lengths[2] + 1u;
        for (size_t k = field_start; n_fields > 0u && k <= body_length; ++k) {
            if (k == body_length || body[k] == ',') {
                int32_t value = 0;
                if (!pl1_parse_field(body + field_start, k - field_start, &value)) {
                    return pl1_refuse(robot, reply, 0u, PL1_E_MALFORMED);
                }
                if (index < PL1_MAX_CHANNELS + 1u) {
                    fields[index] = value;
                }
                ++index;
                field_start = k + 1u;
            }
        }
    }
    const uint16_t seq16 = (uint16_t)seq;
    if (kind != 'H' && kind != 'Q' && kind != 'T' && kind != 'S') {
        return pl1_refuse(robot, reply, seq16, PL1_E_UNKNOWN_KIND); /* a robot's kind */
    }
    if (kind != 'T' && n_fields != 0u) {
        return pl1_refuse(robot, reply, seq16, PL1_E_RANGE);
    }
    if (kind == 'T') {
        if (n_fields != board->n_joints) {
            return pl1_refuse(robot, reply, seq16, PL1_E_RANGE);
        }
        for (size_t j = 0; j < n_fields; ++j) {
            if (fields[j] > PL1_MAX_TARGET_URAD || fields[j] < -PL1_MAX_TARGET_URAD) {
                return pl1_refuse(robot, reply, seq16, PL1_E_RANGE);
            }
        }
    }
    robot->answered++;
    if (kind == 'H') {
        const int32_t shape[2] = {board->n_joints, board->n_pads};
        return pl1_encode(reply, seq16, 'I', shape, 2u, PL1_TIME_NONE);
    }
    if (kind == 'Q') {
        uint16_t force_mn[PL1_MAX_CHANNELS];
        int32_t force[PL1_MAX_CHANNELS];
        if (board->read_forces_mn(board->context, force_mn) != 0) {
            robot->answered--;
            return pl1_refuse(robot, reply, seq16, PL1_E_ROBOT);
        }
        for (uint8_t i = 0; i < board->n_pads; ++i) {
            force[i] = force_mn[i];
        }
        const uint32_t now = board->time_ms(board->context);
        return pl1_encode(reply, seq16, 'F', force, board->n_pads, &now);
    }
    if (kind == 'T') {
        board->apply_targets_urad(board->context, fields);
        robot->holding_targets = 1u;
    } else {
        pl1_safe_posture(robot, board);
    }
    const uint32_t now = board->time_ms(board->context);
    robot->last_command_ms = now;
    return pl1_encode(reply, seq16, 'A', (const int32_t *)0, 0u, &now);
}
