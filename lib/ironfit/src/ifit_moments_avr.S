/*
 * AVR fast path of the per-sample moment update (ifit_mom_add).
 *
 * void ifit_mom_accumulate(ifit_moments *m, int16_t x, int16_t y, int16_t z)
 * (ifit_moments_int.h): n += 1 and the sample's 34 monomials (degree 1..4)
 * added to m->s1, s2, s3, s4; ifit_mom_add does the checks. Same result,
 * bit for bit, as the portable C in ifit_moments.c (test/avr_moments runs
 * both in simavr and compares them); it exists because avr-gcc turns 64- and
 * 96-bit arithmetic into library calls that cost about 15,000 cycles a
 * sample, almost four times this routine (about 4,000).
 *
 * Method: sign-magnitude. |x|,|y|,|z| (16 bit) and the six degree-2
 * magnitudes |q| (<= 2^30) are kept in a stack frame with their signs; every
 * higher monomial is |q|*|v| or |q|*|q| by the hardware 8x8 multiplier
 * (product scanning into P0..P7), then added to or subtracted from its
 * little-endian two's complement accumulator. The accumulators are walked in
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
#define SG r11          /* 0: add the product, else subtract it */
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

/* Frame (Y-relative; the first byte is Y+1). Records are sign byte (0/1)
 * then the magnitude, little-endian. */
#define FR_X 1
#define FR_Y 4
#define FR_Z 7
#define FR_Q0 10        /* xx, xy, xz, yy, yz, zz: 5 bytes each */
#define FR_Q1 15
#define FR_Q2 20
#define FR_Q3 25
#define FR_Q4 30
#define FR_Q5 35
#define FRAME 39


/* s1 accumulator at Z (int32) += sign-extended int16 lo:hi; Z += 4 */
.macro ACC_S16 lo, hi
  mov OFFA, \hi
  lsl OFFA
  sbc OFFA, OFFA
  ld r0, Z
  add r0, \lo
  st Z+, r0
  ld r0, Z
  adc r0, \hi
  st Z+, r0
  ld r0, Z
  adc r0, OFFA
  st Z+, r0
  ld r0, Z
  adc r0, OFFA
  st Z+, r0
.endm

/* Z[0..ntotal) += P0..P(nlow-1) (SG == 0) or -= (SG != 0), Z += ntotal.
 * A subtraction adds the ones' complement with a carry in: the low bytes
 * then get acc - P, and a carry out means no borrow. So both signs share one
 * add chain, and the high bytes are touched only when the carry says so (a
 * carry when adding, no carry when subtracting), which is rare: most
 * samples skip them. COM sets the carry, so it is the carry in. */
.macro ACC_LAZY nlow, ntotal
  movw r26, r30                        /* X: the end of the accumulator */
  adiw r26, \ntotal
  clc
  tst SG
  breq 1f
  .irp i, 2, 3, 4, 5, 6, 7, 8, 9       /* P0..P7 are r2..r9 */
  com r\i
  .endr
1:
  .irp i, 2, 3, 4, 5, 6, 7, 8, 9
  .if (\i - 2) < \nlow
  ld r0, Z
  adc r0, r\i
  st Z+, r0
  .endif
  .endr
  brcs 2f
  tst SG                               /* no carry: a borrow if subtracting */
  breq 7f
  rcall prop_dec
  rjmp 7f
2:
  tst SG                               /* carry: a carry if adding */
  brne 7f
  rcall prop_inc
7:
  movw r30, r26
.endm

/* q record at \ok = |v_i| * |v_j| with sign s_i ^ s_j (qprod, below),
 * accumulated into s2 at Z */
.macro Q_PRODUCT oi, oj, ok
  ldi OFFA, \oi
  ldi OFFB, \oj
  ldi A2, \ok
  rcall qprod
.endm

.macro MOM3 oq, ov
  ldi OFFA, \oq
  ldi OFFB, \ov
  rcall mom3
.endm

.macro MOM4 oa, ob
  ldi OFFA, \oa
  ldi OFFB, \ob
  rcall mom4
.endm

/* same first factor as the previous MOM4: it is still in A0..A3, SA */
.macro MOM4SQ oa
  ldi OFFA, \oa
  rcall mom4sq
.endm

.macro MOM4B ob
  ldi OFFB, \ob
  rcall mom4b
.endm

.macro MOM3B ov
  ldi OFFB, \ov
  rcall mom3b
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
     (x r23:r22, y r21:r20, z r19:r18) */
  movw r30, r24
  ld r26, Z
  ldd r27, Z+1
  adiw r26, 1
  st Z, r26
  std Z+1, r27
  adiw r30, 4
  movw r24, r22
  ldi OFFB, FR_X
  rcall take16
  movw r24, r20
  ldi OFFB, FR_Y
  rcall take16
  movw r24, r18
  ldi OFFB, FR_Z
  rcall take16

  /* degree 2: xx xy xz yy yz zz, stored for the higher degrees and
     accumulated into s2 while still in registers */
  Q_PRODUCT FR_X, FR_X, FR_Q0
  Q_PRODUCT FR_X, FR_Y, FR_Q1
  Q_PRODUCT FR_X, FR_Z, FR_Q2
  Q_PRODUCT FR_Y, FR_Y, FR_Q3
  Q_PRODUCT FR_Y, FR_Z, FR_Q4
  Q_PRODUCT FR_Z, FR_Z, FR_Q5

  /* degree 3: xxx xxy xxz xyy xyz xzz yyy yyz yzz zzz */
  MOM3 FR_Q0, FR_X
  MOM3B FR_Y
  MOM3B FR_Z
  MOM3 FR_Q1, FR_Y
  MOM3B FR_Z
  MOM3 FR_Q2, FR_Z
  MOM3 FR_Q3, FR_Y
  MOM3B FR_Z
  MOM3 FR_Q4, FR_Z
  MOM3 FR_Q5, FR_Z

  /* degree 4, canonical order xxxx .. zzzz as products of degree-2 terms */
  MOM4SQ FR_Q0
  MOM4B FR_Q1
  MOM4B FR_Q2
  MOM4B FR_Q3
  MOM4B FR_Q4
  MOM4B FR_Q5
  MOM4 FR_Q1, FR_Q3
  MOM4B FR_Q4
  MOM4B FR_Q5
  MOM4 FR_Q2, FR_Q5
  MOM4SQ FR_Q3
  MOM4B FR_Q4
  MOM4B FR_Q5
  MOM4 FR_Q4, FR_Q5
  MOM4SQ FR_Q5

  /* the shared epilogue: frees the frame, restores r2..r17, r28, r29, returns */
  clr r1
  adiw r28, FRAME
  ldi r30, 18
  jmp __epilogue_restores__
  .size ifit_mom_accumulate, .-ifit_mom_accumulate

/* X = Y + \off (frame address of a record) */
.macro FRAME_PTR off
  movw r26, r28
  add r26, \off
  adc r27, ZERO
.endm

/* degree 1: the coordinate in r25:r24 into the int32 accumulator at Z
 * (Z += 4), then its record (sign, |v|) at frame offset OFFB */
take16:
  ACC_S16 r24, r25
  FRAME_PTR OFFB
  clr OFFA
  tst r25
  brpl 1f
  com r25
  neg r24
  sbci r25, 0xFF
  inc OFFA
1:
  st X+, OFFA
  st X+, r24
  st X, r25
  ret

/* degree 2: |v| at frame offset OFFA times |v| at OFFB (16 x 16 bits),
 * stored as the q record at frame offset A2 and added to the int64
 * accumulator at Z (falls through into acc_q) */
qprod:
  FRAME_PTR OFFA
  ld SA, X+
  ld A0, X+
  ld A1, X
  FRAME_PTR OFFB
  ld SG, X+
  eor SG, SA
  ld B0, X+
  ld B1, X
  mul A0, B0
  movw P0, r0
  clr P2
  clr P3
  mul A0, B1
  add P1, r0
  adc P2, r1
  adc P3, ZERO
  mul A1, B0
  add P1, r0
  adc P2, r1
  adc P3, ZERO
  mul A1, B1
  add P2, r0
  adc P3, r1
  FRAME_PTR A2
  st X+, SG
  st X+, P0
  st X+, P1
  st X+, P2
  st X, P3
/* degree 2: the product in P0..P3 into the int64 accumulator at Z (as a
 * 6-byte product, so degrees 2 and 3 share one accumulate) */
acc_q:
  clr P4
  clr P5
  rjmp acc6_8

/* degree 3: |q| (4 bytes) * |v| (2 bytes) into the int64 accumulator at Z */
mom3:
  FRAME_PTR OFFA
  ld SA, X+
  ld A0, X+
  ld A1, X+
  ld A2, X+
  ld A3, X
mom3b:
  FRAME_PTR OFFB
  ld SG, X+
  eor SG, SA
  ld B0, X+
  ld B1, X
  mul A0, B0
  movw P0, r0
  clr P2
  clr P3
  clr P4
  clr P5
  PART A0, B1, P1, P2, P3
  PART A1, B0, P1, P2, P3
  PART A1, B1, P2, P3, P4
  PART A2, B0, P2, P3, P4
  PART A2, B1, P3, P4, P5
  PART A3, B0, P3, P4, P5
  mul A3, B1
  add P4, r0
  adc P5, r1
acc6_8:
  ACC_LAZY 6, 8
  ret

/* degree 4: |q| * |q| (4 x 4 bytes) into the 96-bit accumulator at Z */
mom4:
  FRAME_PTR OFFA
  ld SA, X+
  ld A0, X+
  ld A1, X+
  ld A2, X+
  ld A3, X
mom4b:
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
  clr P4
  clr P5
  clr P6
  clr P7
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
acc8_12:
  ACC_LAZY 8, 12
  ret

/* degree 4, a square |q|^2: the six cross products once, doubled, plus
 * the four byte squares (which do not overlap). SG = 0: a square is >= 0. */
mom4sq:
  FRAME_PTR OFFA
  ld SA, X+
  ld A0, X+
  ld A1, X+
  ld A2, X+
  ld A3, X
  clr SG
  clr P0
  clr P1
  clr P2
  clr P3
  clr P4
  clr P5
  clr P6
  clr P7
  PART A0, A1, P1, P2, P3
  PART A0, A2, P2, P3, P4
  PART A0, A3, P3, P4, P5
  PART A1, A2, P3, P4, P5
  PART A1, A3, P4, P5, P6
  PART A2, A3, P5, P6, P7
  lsl P1
  rol P2
  rol P3
  rol P4
  rol P5
  rol P6
  rol P7
  mul A0, A0
  movw r22, r0
  mul A1, A1
  movw r24, r0
  mul A2, A2
  movw r26, r0
  mul A3, A3
  add P0, r22
  adc P1, r23
  adc P2, r24
  adc P3, r25
  adc P4, r26
  adc P5, r27
  adc P6, r0
  adc P7, r1
  rjmp acc8_12

/* carry (+1) / borrow (-1) into Z[..X), stopping when it is absorbed */
prop_inc:
  cp r30, r26
  cpc r31, r27
  breq 1f
  ld OFFA, Z
  inc OFFA
  st Z+, OFFA
  breq prop_inc
1:
  ret
prop_dec:
  cp r30, r26
  cpc r31, r27
  breq 1f
  ld OFFA, Z
  subi OFFA, 1
  st Z+, OFFA
  brcs prop_dec
1:
  ret

#endif /* __AVR__ && !IFIT_MOM_PORTABLE */
