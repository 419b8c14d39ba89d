/*
 * AVR fast path of the per-sample moment update (ifit_mom_add).
 *
 * void ifit_mom_accumulate(ifit_moments *m, int16_t x, int16_t y, int16_t z)
 * (ifit_moments_int.h): n += 1 and the sample's 34 monomials (degree 1..4)
 * added to m->s1, s2, s3, s4; ifit_mom_add does the checks. Same result,
 * bit for bit, as the portable C in ifit_moments.c (test/avr_moments runs
 * both in simavr and compares them); it exists because avr-gcc turns 64- and
 * 96-bit arithmetic into library calls that cost about 15,000 cycles a
 * sample, two and a half times this routine (about 6,100).
 *
 * Method: sign-magnitude. |x|,|y|,|z| (16 bit) and the six degree-2
 * magnitudes |q| (<= 2^30) are kept in a stack frame with their signs, all
 * as 4-byte magnitudes; every monomial of degree 2 to 4 is one 4 x 4 byte
 * product of two of them by the hardware 8x8 multiplier (product scanning
 * into P0..P7), then added to or subtracted from its little-endian two's
 * complement accumulator. One product routine and one accumulate serve
 * every degree, and the terms of each degree are one loop over rows (the
 * zero high bytes of the smaller factors and the loops cost about 1,650
 * cycles a sample, and save 410 bytes of flash against a routine per
 * degree and a call per term). The accumulators are walked in
 * struct order with Z, so the layout of ifit_moments (n at 0, s1[3] int32 at
 * 4, s2[6] int64 at 16, s3[10] int64 at 64, s4[15] 96-bit at 144) is part of
 * this contract; ifit_moments.c checks the offsets at compile time.
 */
#if defined(__AVR__) && !defined(IFIT_MOM_PORTABLE)
#include <avr/io.h>

#define P0 r2
#define P1 r3
#define P2 r4
#define P3 r5
#define P4 r6
#define P5 r7
#define P6 r8
#define P7 r9
#define ZERO r10
#define SG r11          /* 0: add the product, 0xFF: subtract it (its sign extension) */
#define SA r12          /* sign of the first factor, kept across calls */
#define OFFA r16        /* frame offsets of the two factors */
#define OFFB r17
#define A0 r18
#define A1 r19
#define A2 r20
#define A3 r21
#define B0 r22
#define B1 r23
#define B2 r24
#define B3 r25

/* Frame (Y-relative; the first byte is Y+1). A record is a sign byte (0 or
 * 0xFF), the magnitude in 4 bytes little-endian (a coordinate's top two are
 * 0), so every monomial is one 4 x 4 byte product of two records, and the offsets
 * of the partners the record's row of terms starts at: REC_S for degrees 2
 * and 3 (the coordinates from the record's last factor on: a coordinate's
 * own offset), REC_T for degree 4 (the q records from the first with that
 * factor on). Each degree's terms are then, in canonical order, the pairs
 * (L, R) for L in its first factors and R from L's start to the last. */
#define RS 7            /* bytes a record */
#define REC_S 5
#define REC_T 6
#define FR_X 1
#define FR_Y (FR_X + RS)
#define FR_Z (FR_X + 2 * RS)
#define FR_Q0 (FR_X + 3 * RS)  /* xx, xy, xz, yy, yz, zz */
#define FR_Q3 (FR_Q0 + 3 * RS)
#define FR_Q5 (FR_Q0 + 5 * RS)
#define FRAME (FR_Q5 + RS - 1)
#define QAT r14         /* frame offset of the next q record (degree 2) */


/* s1 accumulator at Z (int32) += sign-extended int16 lo:hi; Z += 4 */
.macro ACC_S16 lo, hi
  mov r26, \hi
  lsl r26
  sbc r26, r26
  ld r0, Z
  add r0, \lo
  st Z+, r0
  ld r0, Z
  adc r0, \hi
  st Z+, r0
  ld r0, Z
  adc r0, r26
  st Z+, r0
  ld r0, Z
  adc r0, r26
  st Z+, r0
.endm

/* X = Y + \off (frame address of a record) */
.macro FRAME_PTR off
  movw r26, r28
  add r26, \off
  adc r27, ZERO
.endm

/* One degree's terms: for OFFA = first..last left records, OFFB from the
 * record's start (byte \field) to \rlast: term_a (which loads both factors)
 * for the first of a row, term_b (the same first factor) for the rest. */
.macro ROWS first, last, field, rlast, term_a, term_b
  ldi OFFA, \first
1:
  FRAME_PTR OFFA
  adiw r26, \field
  ld OFFB, X
  rcall \term_a
2:
  subi OFFB, -RS
  cpi OFFB, \rlast + 1
  brsh 3f
  rcall \term_b
  rjmp 2b
3:
  subi OFFA, -RS
  cpi OFFA, \last + 1
  brlo 1b
.endm

/* one partial product a*b into the 3-byte window (w0, w1, w2) */
.macro PART a, b, w0, w1, w2
  mul \a, \b
  add \w0, r0
  adc \w1, r1
  adc \w2, ZERO
.endm

  /* plain .text: out of the window next to libm (IFIT_NEAR_FP, ifit_pgm.h) */
  .section .text,"ax",@progbits
  .global ifit_mom_accumulate
  .type ifit_mom_accumulate, @function
ifit_mom_accumulate:
  /* libgcc's shared prologue (as -mcall-prologues uses it): saves r2..r17,
     r28, r29, makes a FRAME-byte frame at Y+1 and comes back at 1: */
  ldi r26, lo8(FRAME)
  ldi r27, hi8(FRAME)
  ldi r30, lo8(gs(1f))
  ldi r31, hi8(gs(1f))
  jmp __prologue_saves__
1:
  clr ZERO

  /* n += 1 (16 bit), then degree 1 from the signed arguments
     (x r23:r22, y r21:r20, z r19:r18) with each one's degree-4 start */
  movw r30, r24
  ld r26, Z
  ldd r27, Z+1
  adiw r26, 1
  st Z, r26
  std Z+1, r27
  adiw r30, 4
  movw r24, r22
  ldi OFFB, FR_X
  ldi OFFA, FR_Q0       /* xx .. */
  rcall take16
  movw r24, r20
  ldi OFFB, FR_Y
  ldi OFFA, FR_Q3       /* yy .. */
  rcall take16
  movw r24, r18
  ldi OFFB, FR_Z
  ldi OFFA, FR_Q5       /* zz */
  rcall take16

  /* degree 2: xx xy xz yy yz zz, stored as the q records */
  ldi OFFA, FR_Q0
  mov QAT, OFFA
  ROWS FR_X, FR_Z, REC_S, FR_Z, qterm, qterm_b
  /* degree 3: xxx xxy xxz xyy xyz xzz yyy yyz yzz zzz */
  ROWS FR_Q0, FR_Q5, REC_S, FR_Z, term8, term8_b
  /* degree 4: xxxx .. zzzz as products of degree-2 terms */
  ROWS FR_Q0, FR_Q5, REC_T, FR_Q5, term12, term12_b

  /* the shared epilogue: frees the frame, restores r2..r17, r28, r29, returns */
  clr r1
  adiw r28, FRAME
  ldi r30, 18
  jmp __epilogue_restores__
  .size ifit_mom_accumulate, .-ifit_mom_accumulate

/* degree 1: the coordinate in r25:r24 into the int32 accumulator at Z
 * (Z += 4), then its record at frame offset OFFB, with OFFA its REC_T */
take16:
  ACC_S16 r24, r25
  FRAME_PTR OFFB
  clr r0
  tst r25
  brpl 1f
  com r25
  neg r24
  sbci r25, 0xFF
  dec r0
1:
  st X+, r0
  st X+, r24
  st X+, r25
  st X+, ZERO
  st X+, ZERO
  st X+, OFFB
  st X, OFFA
  ret

/* The terms: the product, then the accumulate with the accumulator's width
 * in r26. A q record (qterm) gets the sign and the low 4 bytes of its
 * product (the rest is 0), and its starts from its last factor OFFB's. */
qterm:
  rcall mula
  rjmp 1f
qterm_b:
  rcall mulb
1:
  adiw r26, REC_T - 4    /* mulb left X at the last factor's byte 4 */
  ld r0, X
  FRAME_PTR QAT
  st X+, SG
  st X+, P0
  st X+, P1
  st X+, P2
  st X+, P3
  st X+, OFFB
  st X, r0
  ldi r26, RS
  add QAT, r26
  rjmp acc8
term12:
  rcall mula
  rjmp acc12
term12_b:
  rcall mulb
acc12:
  ldi r26, 12
  rjmp acc
term8_b:
  rcall mulb
  rjmp acc8
term8:
  rcall mula
acc8:
  ldi r26, 8
/* Z[0..r26) += P0..P7 (SG == 0) or -= (SG != 0), Z += r26 (8 or 12).
 * A subtraction adds the ones' complement with a carry in: the low bytes
 * then get acc - P, and a carry out means no borrow. So both signs share one
 * add chain, and the high bytes are touched only when the carry says so (a
 * carry when adding, no carry when subtracting), which is rare: most
 * samples skip them; then they get the product's sign extension (SG) and
 * the carry. COM sets the carry, so it is the carry in. */
acc:
  add r26, r30           /* X: the end of the accumulator */
  mov r27, r31
  adc r27, ZERO
  clc
  tst SG
  breq 1f
  .irp i, 2, 3, 4, 5, 6, 7, 8, 9       /* P0..P7 are r2..r9 */
  com r\i
  .endr
1:
  .irp i, 2, 3, 4, 5, 6, 7, 8, 9
  ld r0, Z
  adc r0, r\i
  st Z+, r0
  .endr
  brcs 2f                /* TST and branches keep the carry */
  tst SG
  brne 3f                /* no carry: a borrow if subtracting */
4:
  movw r30, r26
  ret
2:
  tst SG
  brne 4b                /* carry: a carry if adding */
3:                       /* CPSE keeps it too; Z and X are less than 256 apart */
  cpse r30, r26
  rjmp 5f
  ret
5:
  ld r0, Z
  adc r0, SG
  st Z+, r0
  rjmp 3b

/* |record at OFFA| * |record at OFFB| (4 x 4 bytes) into P0..P7, the signs'
 * xor into SG; mulb keeps A0..A3 and SA from the last call */
mula:
  FRAME_PTR OFFA
  ld SA, X+
  ld A0, X+
  ld A1, X+
  ld A2, X+
  ld A3, X
mulb:
  FRAME_PTR OFFB
  ld SG, X+
  eor SG, SA
  ld B0, X+
  ld B1, X+
  ld B2, X+
  ld B3, X
  mul A0, B0
  movw P0, r0
  clr P2
  clr P3
  movw P4, P2
  movw P6, P2
  PART A0, B1, P1, P2, P3
  PART A1, B0, P1, P2, P3
  PART A0, B2, P2, P3, P4
  PART A1, B1, P2, P3, P4
  PART A2, B0, P2, P3, P4
  PART A0, B3, P3, P4, P5
  PART A1, B2, P3, P4, P5
  PART A2, B1, P3, P4, P5
  PART A3, B0, P3, P4, P5
  PART A1, B3, P4, P5, P6
  PART A2, B2, P4, P5, P6
  PART A3, B1, P4, P5, P6
  PART A2, B3, P5, P6, P7
  PART A3, B2, P5, P6, P7
  mul A3, B3
  add P6, r0
  adc P7, r1
  ret

#endif /* __AVR__ && !IFIT_MOM_PORTABLE */
